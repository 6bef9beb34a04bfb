// Learning curves (uPlot, with the plateau marker as in the paper's Fig. 12) and the body model's
// error histogram (SVG, as Fig. 9: errors without and with the body model's corrections).
import uPlot from '../vendor/uplot/uPlot.esm.js'; // copied by scripts/build-web.sh
import { downsampleColumns, kMaxChartPoints } from '../lib/downsample.js';
import { histogram } from '../lib/stats.js';

/** A colour of the page's theme (app.css custom properties: light or dark by prefers-color-scheme). */
export function themeColor(name, fallback) {
  const v = getComputedStyle(document.documentElement).getPropertyValue(name).trim();
  return v || fallback;
}

/** uPlot axes in the theme's ink and grid colours. */
export function themedAxes(xLabel, yLabel) {
  const ink = themeColor('--muted', '#64748b');
  const grid = { stroke: themeColor('--line-soft', '#e2e8f0'), width: 1 };
  return [{ label: xLabel, stroke: ink, grid, ticks: grid }, { label: yLabel, stroke: ink, grid, ticks: grid }];
}

export class CurvesChart {
  constructor(root) {
    this.root = root;
    this.plateau = null;
    const width = Math.max(260, root.clientWidth || 400);
    const plateauPlugin = {
      hooks: {
        draw: (u) => {
          if (this.plateau === null || this.plateau === undefined) return;
          const x = u.valToPos(this.plateau, 'x', true);
          if (!Number.isFinite(x)) return;
          const ctx = u.ctx;
          ctx.save();
          ctx.strokeStyle = '#b45309';
          ctx.setLineDash([6, 4]);
          ctx.lineWidth = 2;
          ctx.beginPath();
          ctx.moveTo(x, u.bbox.top);
          ctx.lineTo(x, u.bbox.top + u.bbox.height);
          ctx.stroke();
          // the label beside its line (right of it, or left near the right edge), on the panel colour
          const px = devicePixelRatio;
          ctx.font = `${12 * px}px system-ui, sans-serif`;
          const w = ctx.measureText('plateau').width;
          const right = x + 6 * px + w < u.bbox.left + u.bbox.width;
          const tx = right ? x + 6 * px : x - 6 * px - w;
          ctx.setLineDash([]);
          ctx.fillStyle = themeColor('--panel', '#fff');
          ctx.fillRect(tx - 2 * px, u.bbox.top + 2 * px, w + 4 * px, 16 * px);
          ctx.fillStyle = themeColor('--warn', '#b45309');
          ctx.fillText('plateau', tx, u.bbox.top + 14 * px);
          ctx.restore();
        },
      },
    };
    this.u = new uPlot({
      width,
      height: 240,
      scales: { x: { time: false }, y: { range: [0, 1] } },
      axes: themedAxes('samples', 'precision'),
      series: [
        { label: 'samples' },
        { label: 'real', stroke: themeColor('--series-real', '#2563eb'), width: 2 },
        { label: 'estimated', stroke: themeColor('--series-est', '#dc2626'), width: 2, dash: [5, 3] },
      ],
      plugins: [plateauPlugin],
    }, [[], [], []], root);
    new ResizeObserver(() => {
      const w = root.clientWidth;
      if (w > 100 && Math.abs(w - this.u.width) > 4) this.u.setSize({ width: w, height: 240 });
    }).observe(root);
  }

  /** points: [{sample, real, estimated}], kept to ≤ kMaxChartPoints. */
  setData(points, plateauAt) {
    this.plateau = plateauAt;
    const cols = [points.map((p) => p.sample), points.map((p) => p.real), points.map((p) => p.estimated)];
    this.u.setData(downsampleColumns(cols, kMaxChartPoints));
    this.root.dataset.points = String(points.length);
  }
}

const SVG = 'http://www.w3.org/2000/svg';
function el(name, attrs) {
  const e = document.createElementNS(SVG, name);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, String(v));
  return e;
}

/** Two histograms of reach errors in mm over the same bins; `with` may be empty. */
export function drawErrorHistogram(root, without, withCorr, { binMm = 2, maxMm = 40 } = {}) {
  const h0 = histogram(without, binMm, maxMm);
  const h1 = histogram(withCorr, binMm, maxMm);
  const norm = (h, n) => h.counts.map((c) => (n ? c / n : 0));
  const a = norm(h0, without.length);
  const b = norm(h1, withCorr.length);
  const top = Math.max(0.05, ...a, ...b);
  const W = 420;
  const H = 200;
  const L = 36;
  const B = 30;
  const svg = el('svg', { viewBox: `0 0 ${W} ${H}`, role: 'img', 'aria-label': 'histogram of reaching errors in millimetres' });
  const n = a.length;
  const bw = (W - L - 8) / n;
  for (let i = 0; i < n; ++i) {
    const x = L + i * bw;
    const ha = ((H - B - 10) * a[i]) / top;
    const hb = ((H - B - 10) * b[i]) / top;
    svg.append(el('rect', { x: x + 1, y: H - B - ha, width: bw / 2 - 1, height: ha, class: 'bar-without' }));
    if (withCorr.length) svg.append(el('rect', { x: x + bw / 2, y: H - B - hb, width: bw / 2 - 1, height: hb, class: 'bar-with' }));
    if (i % 5 === 0) {
      const t = el('text', { x, y: H - B + 14, class: 'tick' });
      t.textContent = String(h0.edges[i]);
      svg.append(t);
    }
  }
  const ten = L + (10 / binMm) * bw;
  svg.append(el('line', { x1: ten, x2: ten, y1: 4, y2: H - B, class: 'limit' }));
  const tl = el('text', { x: ten + 3, y: 14, class: 'tick' });
  tl.textContent = '1 cm';
  svg.append(tl);
  const xl = el('text', { x: W / 2, y: H - 4, class: 'axis' });
  xl.textContent = `error (mm; last bin ≥ ${maxMm})`;
  svg.append(xl);
  svg.append(el('line', { x1: L, x2: W - 8, y1: H - B, y2: H - B, class: 'axisline' }));
  root.replaceChildren(svg);
  const legend = document.createElement('p');
  legend.className = 'legend';
  legend.innerHTML = `<span class="sw without"></span> without corrections (${without.length})` + (withCorr.length ? ` <span class="sw with"></span> with corrections (${withCorr.length})` : '');
  root.append(legend);
}
