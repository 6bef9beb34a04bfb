// CSV (RFC 4180) for the page's downloads and for the experiments' CSV files: a writer that quotes
// what needs quoting and writes null/undefined as an empty field, and a reader for the CLI's files.

/** One field: numbers as JS writes them (shortest round trip), null/undefined/NaN empty, quoted if needed. */
export function csvField(v) {
  if (v === null || v === undefined) return '';
  if (typeof v === 'number') return Number.isFinite(v) ? String(v) : '';
  if (typeof v === 'boolean') return v ? 'true' : 'false';
  const s = Array.isArray(v) ? v.join(' ') : String(v);
  return /[",\r\n]/.test(s) || /^\s|\s$/.test(s) ? `"${s.replaceAll('"', '""')}"` : s;
}

/** Text of a CSV with a header line: columns = [{name, get(row)}] or names (row[name]). Lines end in \n. */
export function toCsv(columns, rows) {
  const cols = columns.map((c) => (typeof c === 'string' ? { name: c, get: (r) => r[c] } : c));
  const lines = [cols.map((c) => csvField(c.name)).join(',')];
  for (const r of rows) lines.push(cols.map((c) => csvField(c.get(r))).join(','));
  return `${lines.join('\n')}\n`;
}

/** Parses CSV text → {header: [...], rows: [{name: text}]} (quoted fields, "" escapes, CRLF). */
export function parseCsv(text) {
  const records = [];
  let field = '';
  let record = [];
  let quoted = false;
  let i = 0;
  const s = String(text);
  while (i < s.length) {
    const c = s[i];
    if (quoted) {
      if (c === '"' && s[i + 1] === '"') { field += '"'; i += 2; continue; }
      if (c === '"') { quoted = false; ++i; continue; }
      field += c;
      ++i;
      continue;
    }
    if (c === '"' && field === '') { quoted = true; ++i; continue; }
    if (c === ',') { record.push(field); field = ''; ++i; continue; }
    if (c === '\n' || c === '\r') {
      record.push(field);
      records.push(record);
      field = '';
      record = [];
      i += c === '\r' && s[i + 1] === '\n' ? 2 : 1;
      continue;
    }
    field += c;
    ++i;
  }
  if (field !== '' || record.length) {
    record.push(field);
    records.push(record);
  }
  const nonEmpty = records.filter((r) => !(r.length === 1 && r[0] === ''));
  const [header = [], ...body] = nonEmpty;
  return { header, rows: body.map((r) => Object.fromEntries(header.map((h, k) => [h, r[k] ?? '']))) };
}

/** A number from a CSV field: null for empty or not a number. */
export function csvNumber(text) {
  if (text === undefined || text === null || String(text).trim() === '') return null;
  const n = Number(text);
  return Number.isFinite(n) ? n : null;
}
