// The keyboard seen from above, drawn to scale from the Layout JSON: keys are HTML buttons (so
// they are focusable and labelled), the drawing (object, arm, candidates, goal samples) is an SVG
// layer above them that lets clicks through.
import { makeTransform, layoutBounds, keyLabel, armPolyline, assumedArmBase, keyAt } from '../lib/layout.js';
import { nextKeyIndex } from '../lib/keynav.js';

const SVG = 'http://www.w3.org/2000/svg';

function svgEl(name, attrs = {}) {
  const el = document.createElementNS(SVG, name);
  for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, String(v));
  return el;
}

export class KeyboardView {
  /** onKey(keyIndex) is called when a key is clicked or activated with Enter/Space. */
  constructor(root, { onKey }) {
    this.root = root;
    this.onKey = onKey;
    this.layout = null;
    this.base = null;
    this.buttons = [];
    this.svg = null;
    this.t = null;
    this.enabled = true;
    this.focusIndex = 0; // roving focus: the one key in the Tab order
    root.setAttribute('role', 'group');
    new ResizeObserver(() => this.relayout()).observe(root);
  }

  /** Makes key i the keyboard's Tab stop (and focuses it when asked). */
  rove(i, focus) {
    this.focusIndex = i;
    this.buttons.forEach((b, j) => { b.tabIndex = j === i ? 0 : -1; });
    if (focus) this.buttons[i]?.focus();
  }

  setLayout(layout, base) {
    if (layout === this.layout && (!base || (this.base && base[0] === this.base[0] && base[1] === this.base[1]))) return;
    this.layout = layout;
    this.base = base ?? assumedArmBase(layout);
    this.root.replaceChildren();
    // Keys in reading order (top row first, left to right) for assistive technology; arrows move.
    const order = layout.keys.map((k, i) => i).sort((a, b) => layout.keys[b].y0_m - layout.keys[a].y0_m || layout.keys[a].x0_m - layout.keys[b].x0_m);
    this.buttons = new Array(layout.keys.length);
    for (const i of order) {
      const key = layout.keys[i];
      const b = document.createElement('button');
      b.type = 'button';
      b.className = 'key';
      b.textContent = keyLabel(key);
      b.setAttribute('aria-label', `key ${key.note}, ${key.duration_s} s`);
      b.dataset.key = String(i);
      b.addEventListener('click', () => { this.rove(i); this.onKey(i); });
      b.addEventListener('keydown', (ev) => {
        const j = nextKeyIndex(layout, i, ev.key);
        if (['ArrowLeft', 'ArrowRight', 'ArrowUp', 'ArrowDown', 'Home', 'End'].includes(ev.key)) {
          ev.preventDefault();
          this.rove(j, true);
        }
      });
      this.root.appendChild(b);
      this.buttons[i] = b;
    }
    this.rove(Math.min(this.focusIndex, this.buttons.length - 1));
    this.svg = svgEl('svg', { class: 'overlay', 'aria-hidden': 'true' });
    this.root.appendChild(this.svg);
    this.gArm = svgEl('g', { class: 'arm' });
    this.gCand = svgEl('g', { class: 'cands' });
    this.gBase = svgEl('g', { class: 'base' });
    this.svg.append(this.gBase, this.gCand, this.gArm);
    this.setEnabled(this.enabled);
    this.relayout();
  }

  setEnabled(on) {
    this.enabled = on;
    // Disabled keys leave the Tab order; an observer still sees the labels (aria-disabled).
    for (const b of this.buttons) b.disabled = !on;
  }

  relayout() {
    if (!this.layout) return;
    const width = this.root.clientWidth;
    if (width < 50) return;
    const bounds = layoutBounds(this.layout, [this.base], 0.04);
    const aspect = (bounds.ymax - bounds.ymin) / (bounds.xmax - bounds.xmin);
    const height = Math.max(120, Math.min(window.innerHeight * 0.5, width * aspect));
    this.root.style.height = `${height}px`;
    this.t = makeTransform(bounds, width, height, 6);
    this.svg.setAttribute('width', width);
    this.svg.setAttribute('height', height);
    this.layout.keys.forEach((k, i) => {
      const r = this.t.rect(k.x0_m, k.y0_m, k.x1_m, k.y1_m);
      Object.assign(this.buttons[i].style, { left: `${r.x}px`, top: `${r.y}px`, width: `${r.w}px`, height: `${r.h}px`, fontSize: `${Math.max(9, Math.min(16, r.w / 4))}px` });
    });
    this.gBase.replaceChildren();
    const [bx, by] = this.t.toScreen(this.base);
    this.gBase.append(svgEl('circle', { cx: bx, cy: by, r: 9, class: 'arm-base' }));
    this.draw(this.last ?? {});
  }

  /** Redraws the dynamic layers from the page state. */
  draw({ arm, candidates, lit }) {
    this.last = { arm, candidates, lit };
    if (!this.t) return;
    const litSet = new Set((lit ?? []).map((l) => l.key));
    this.buttons.forEach((b, i) => b.classList.toggle('lit', litSet.has(i)));
    // candidates: dots, the chosen one ringed
    this.gCand.replaceChildren();
    if (candidates) {
      for (const p of candidates.positions ?? []) {
        const [x, y] = this.t.toScreen(p);
        this.gCand.append(svgEl('circle', { cx: x, cy: y, r: 3, class: 'cand' }));
      }
      if (candidates.chosen) {
        const [x, y] = this.t.toScreen(candidates.chosen);
        this.gCand.append(svgEl('circle', { cx: x, cy: y, r: 7, class: 'chosen' }));
      }
    }
    // arm (links) and object
    this.gArm.replaceChildren();
    const poly = armPolyline(this.layout, arm);
    if (poly) {
      const pts = poly.map((p) => this.t.toScreen(p).join(',')).join(' ');
      this.gArm.append(svgEl('polyline', { points: pts, class: arm.links ? 'links' : 'links assumed' }));
      for (const p of poly.slice(1, -1)) {
        const [x, y] = this.t.toScreen(p);
        this.gArm.append(svgEl('circle', { cx: x, cy: y, r: 5, class: 'joint' }));
      }
    }
    const obj = arm?.object ?? arm?.fingertip;
    if (obj) {
      const [x, y] = this.t.toScreen(obj);
      this.gArm.append(svgEl('circle', { cx: x, cy: y, r: Math.max(6, 0.008 * this.t.scale), class: 'object' }));
    }
  }
}

/** Small multiples of the keyboard, one per goal, with samples of p(X|S=g) (paper Figs. 7/8). */
export class ScatterView {
  constructor(root) {
    this.root = root;
    this.cells = [];
    this.layout = null;
    this.goals = null;
    this.full = null; // the whole keyboard's viewBox {x, y, w, h}
    this.view = null; // the zoomed one, shared by every goal's cell
  }

  /** Zoom (wheel, about the pointer) and pan (drag) on a cell's SVG; every cell follows. */
  attachZoom(svg) {
    const toView = (ev) => {
      const r = svg.getBoundingClientRect();
      return [this.view.x + ((ev.clientX - r.left) / r.width) * this.view.w, this.view.y + ((ev.clientY - r.top) / r.height) * this.view.h];
    };
    svg.addEventListener('wheel', (ev) => {
      ev.preventDefault();
      const [px, py] = toView(ev);
      const f = ev.deltaY < 0 ? 1 / 1.25 : 1.25;
      const w = Math.min(this.full.w, Math.max(this.full.w / 20, this.view.w * f));
      const k = w / this.view.w;
      this.setView({ x: px - (px - this.view.x) * k, y: py - (py - this.view.y) * k, w, h: this.view.h * k });
    }, { passive: false });
    let drag = null;
    svg.addEventListener('pointerdown', (ev) => {
      drag = { x: ev.clientX, y: ev.clientY, view: { ...this.view } };
      svg.setPointerCapture(ev.pointerId);
      svg.classList.add('dragging');
    });
    svg.addEventListener('pointermove', (ev) => {
      if (!drag) return;
      const r = svg.getBoundingClientRect();
      const dx = ((ev.clientX - drag.x) / r.width) * drag.view.w;
      const dy = ((ev.clientY - drag.y) / r.height) * drag.view.h;
      this.setView({ ...drag.view, x: drag.view.x - dx, y: drag.view.y - dy });
    });
    const end = () => { drag = null; svg.classList.remove('dragging'); };
    svg.addEventListener('pointerup', end);
    svg.addEventListener('pointercancel', end);
  }

  setView(v) {
    this.view = v;
    const box = `${v.x.toFixed(2)} ${v.y.toFixed(2)} ${v.w.toFixed(2)} ${v.h.toFixed(2)}`;
    for (const c of this.cells) c.svg.setAttribute('viewBox', box);
    this.root.dataset.zoom = (this.full.w / v.w).toFixed(2);
  }

  resetZoom() {
    if (this.full) this.setView({ ...this.full });
  }

  /** goals: the demonstration's goals; notes: its notes (to mark the key each goal was played on). */
  setGoals(layout, goals, notes = []) {
    if (layout === this.layout && goals === this.goals) return;
    this.layout = layout;
    this.goals = goals;
    this.root.replaceChildren();
    this.cells = [];
    if (!layout || !goals || !goals.length) {
      const p = document.createElement('p');
      p.className = 'muted';
      p.textContent = 'demonstrate a sequence to see where the robot thinks each goal sounds';
      this.root.append(p);
      return;
    }
    const w = 300;
    const h = Math.max(60, Math.round((w * layout.height_m) / layout.width_m));
    const t = makeTransform({ xmin: 0, xmax: layout.width_m, ymin: 0, ymax: layout.height_m }, w, h, 3);
    this.full = { x: 0, y: 0, w, h };
    this.view = { ...this.full };
    goals.forEach((g, gi) => {
      const fig = document.createElement('figure');
      fig.className = 'cell';
      const cap = document.createElement('figcaption');
      cap.textContent = `goal ${gi + 1}${g.heard_as ? ` (heard as ${g.heard_as}, IOI ${g.ioi_s?.toFixed?.(2) ?? g.ioi_s} s)` : ''}`;
      const svg = svgEl('svg', { viewBox: `0 0 ${w} ${h}`, class: 'mini', role: 'img', 'aria-label': `samples of p(X|S=goal ${gi + 1})` });
      for (const k of layout.keys) {
        const r = t.rect(k.x0_m, k.y0_m, k.x1_m, k.y1_m);
        const played = notes[gi] ? k.note === notes[gi].note && Math.abs(k.duration_s - notes[gi].duration) < 1e-3 : k.note === g.heard_as;
        svg.append(svgEl('rect', { x: r.x, y: r.y, width: r.w, height: r.h, class: played ? 'mkey target' : 'mkey' }));
        const label = svgEl('text', { x: r.x + r.w / 2, y: r.y + r.h / 2 + 4, class: 'mlabel' });
        label.textContent = keyLabel(k);
        svg.append(label);
      }
      const dots = svgEl('g', { class: 'dots' });
      svg.append(dots);
      const count = document.createElement('span');
      count.className = 'count';
      cap.append(' ', count);
      fig.append(cap, svg);
      this.root.append(fig);
      this.attachZoom(svg);
      this.cells.push({ dots, t, count, svg, gi });
    });
  }

  setSamples(goal, positions) {
    const c = this.cells[goal];
    if (!c) return;
    c.dots.replaceChildren();
    const frag = document.createDocumentFragment();
    for (const p of positions) {
      const [x, y] = c.t.toScreen(p);
      frag.append(svgEl('circle', { cx: x.toFixed(1), cy: y.toFixed(1), r: 2, class: 'dot' }));
    }
    c.dots.append(frag);
    c.count.textContent = `· ${positions.length} samples`;
    // the text alternative: where most of the draws fall
    const tally = new Map();
    for (const p of positions) {
      const k = keyAt(this.layout, p);
      tally.set(k, (tally.get(k) ?? 0) + 1);
    }
    const [bestKey, bestN] = [...tally.entries()].sort((a, b) => b[1] - a[1])[0] ?? [-1, 0];
    const where = bestKey >= 0 ? `, ${Math.round((100 * bestN) / positions.length)} % of them on key ${keyLabel(this.layout.keys[bestKey])}` : '';
    c.svg.setAttribute('aria-label', `${positions.length} samples of p(X|S=goal ${c.gi + 1})${where}`);
    c.dots.parentNode.dataset.samples = String(positions.length);
    c.dots.parentNode.dataset.refreshes = String(Number(c.dots.parentNode.dataset.refreshes ?? 0) + 1);
  }
}
