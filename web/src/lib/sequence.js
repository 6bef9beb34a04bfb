// Note sequences "C:0.5 F:0.5 D:0.5 E:1", parsed exactly as the server's sim::ParseSequence
// (sim/src/keyboard.cc) does, so that the page rejects what the server would reject with the
// same words, and formatted as sim::FormatSequence does (durations as C++ ostream %g, 6 digits).

/** Longest sequence the server accepts (sim::kMaxSequenceLength). */
export const kMaxSequenceLength = 1000;
/** Longest note duration the server accepts, seconds. */
export const kMaxDurationS = 10;

export class SequenceError extends Error {
  constructor(message) {
    super(message);
    this.name = 'SequenceError';
  }
}

/** True for "A".."G" with an optional "#" or "b" (sim::IsValidNote). */
export function isValidNote(note) {
  if (typeof note !== 'string' || note.length === 0 || note.length > 2) return false;
  if (note[0] < 'A' || note[0] > 'G') return false;
  return note.length === 1 || note[1] === '#' || note[1] === 'b';
}

// What std::stod accepts when it must consume the whole string: decimal and hexadecimal floats,
// inf/infinity and nan, with an optional sign. Out-of-range values make stod throw (ERANGE),
// which ParseSequence reports as "not a number".
const kDecimal = /^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$/;
const kHex = /^[+-]?0[xX]([0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)([pP][+-]?\d+)?$/;
const kInf = /^[+-]?(inf|infinity)$/i;
const kNan = /^[+-]?nan(\([0-9A-Za-z_]*\))?$/i;

function parseHexFloat(text) {
  const m = /^([+-]?)0[xX]([0-9a-fA-F]*)\.?([0-9a-fA-F]*)(?:[pP]([+-]?\d+))?$/.exec(text);
  const intPart = m[2] || '0';
  const frac = m[3] || '';
  let v = parseInt(intPart, 16);
  for (let i = 0; i < frac.length; ++i) v += parseInt(frac[i], 16) / 16 ** (i + 1);
  v *= 2 ** (m[4] ? parseInt(m[4], 10) : 0);
  return m[1] === '-' ? -v : v;
}

/** Parses like std::stod over the whole string; returns null where ParseSequence says "not a number". */
export function parseDurationLikeStod(text) {
  let value;
  let mantissaNonZero;
  if (kDecimal.test(text)) {
    value = Number(text);
    mantissaNonZero = /[1-9]/.test(text.replace(/[eE].*$/, ''));
  } else if (kHex.test(text)) {
    value = parseHexFloat(text);
    mantissaNonZero = /[1-9a-fA-F]/.test(text.replace(/^[+-]?0[xX]/, '').replace(/[pP].*$/, ''));
  } else if (kInf.test(text)) {
    return text.startsWith('-') ? -Infinity : Infinity;
  } else if (kNan.test(text)) {
    return NaN;
  } else {
    return null;
  }
  // std::stod throws std::out_of_range on overflow and on underflow to zero.
  if (!Number.isFinite(value)) return null;
  if (value === 0 && mantissaNonZero) return null;
  return value;
}

// std::istringstream >> std::string splits at the "C" locale's isspace characters.
const kSpace = /[ \t\n\v\f\r]+/;

/**
 * Parses "C:0.5 F:0.5 D:0.5 E:1" (NOTE:DURATION separated by spaces or commas) into
 * [{note, duration}], throwing SequenceError with the server's message on the first bad token.
 */
export function parseSequence(text) {
  const out = [];
  const tokens = String(text).replaceAll(',', ' ').split(kSpace).filter((t) => t.length > 0);
  for (const token of tokens) {
    if (out.length >= kMaxSequenceLength) {
      throw new SequenceError(`sequence longer than ${kMaxSequenceLength} notes`);
    }
    const colon = token.indexOf(':');
    const shown = token.substring(0, 24);
    if (colon < 0) throw new SequenceError(`sequence token '${shown}' must be NOTE:DURATION, e.g. C:0.5`);
    const note = token.substring(0, colon);
    const dur = token.substring(colon + 1);
    if (!isValidNote(note)) {
      throw new SequenceError(
        `sequence token '${shown}': unknown note '${note.substring(0, 8)}' (A..G with optional # or b)`);
    }
    const d = parseDurationLikeStod(dur);
    if (d === null) {
      throw new SequenceError(`sequence token '${shown}': duration '${dur.substring(0, 12)}' is not a number`);
    }
    if (!(d > 0) || !Number.isFinite(d) || d > kMaxDurationS) {
      throw new SequenceError(`sequence token '${shown}': duration must lie in (0, 10] s`);
    }
    out.push({ note, duration: d });
  }
  if (out.length === 0) throw new SequenceError('empty sequence: give notes like "C:0.5 F:0.5 D:0.5 E:1"');
  return out;
}

/** Like C++ `std::ostream << double` with default flags: %g with 6 significant digits. */
export function formatNumberG(x, precision = 6) {
  if (Number.isNaN(x)) return 'nan';
  if (!Number.isFinite(x)) return x > 0 ? 'inf' : '-inf';
  if (x === 0) return Object.is(x, -0) ? '-0' : '0';
  const exp = Number(x.toExponential(precision - 1).split('e')[1]);
  if (exp < -4 || exp >= precision) {
    const [mant, e] = x.toExponential(precision - 1).split('e');
    const m = mant.includes('.') ? mant.replace(/\.?0+$/, '') : mant;
    const n = Number(e);
    return `${m}e${n < 0 ? '-' : '+'}${String(Math.abs(n)).padStart(2, '0')}`;
  }
  const fixed = x.toFixed(Math.max(0, precision - 1 - exp));
  return fixed.includes('.') ? fixed.replace(/\.?0+$/, '') : fixed;
}

/** The inverse of parseSequence, as sim::FormatSequence: "C:0.5 F:0.5". */
export function formatSequence(notes) {
  return notes.map((n) => `${n.note}:${formatNumberG(n.duration)}`).join(' ');
}

/** Total duration of a sequence in seconds. */
export function sequenceDuration(notes) {
  return notes.reduce((s, n) => s + n.duration, 0);
}
