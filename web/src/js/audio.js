// Web Audio: the demonstration WAV the robot heard (fetched with the session token, decoded and
// played), and a short pluck when a key of the virtual keyboard is clicked.

let ctx = null;
function context() {
  if (!ctx) ctx = new AudioContext();
  if (ctx.state === 'suspended') ctx.resume();
  return ctx;
}

const kSemitone = { C: -9, D: -7, E: -5, F: -4, G: -2, A: 0, B: 2 };

/** Frequency of a note name ("C", "F#", "Bb") in the octave of A4 = 440 Hz. */
export function noteHz(note) {
  const base = kSemitone[note[0]] ?? 0;
  const acc = note[1] === '#' ? 1 : note[1] === 'b' ? -1 : 0;
  return 440 * 2 ** ((base + acc) / 12);
}

/** A short plucked tone for a clicked key. */
export function pluck(note, durationS) {
  const c = context();
  const osc = c.createOscillator();
  const gain = c.createGain();
  osc.type = 'triangle';
  osc.frequency.value = noteHz(note);
  const t = c.currentTime;
  const d = Math.min(durationS, 1.5);
  gain.gain.setValueAtTime(0.25, t);
  gain.gain.exponentialRampToValueAtTime(0.001, t + d);
  osc.connect(gain).connect(c.destination);
  osc.start(t);
  osc.stop(t + d);
}

/** Decodes and plays WAV bytes; resolves with the duration in seconds once it started. */
export async function playWav(arrayBuffer) {
  const c = context();
  const buf = await c.decodeAudioData(arrayBuffer);
  const src = c.createBufferSource();
  src.buffer = buf;
  src.connect(c.destination);
  src.start();
  return buf.duration;
}
