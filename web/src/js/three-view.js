// The 3-D view (three.js): table, keys and the arm's links as cylinders, the object as a yellow
// puck. Redrawn only when the state changed. Without WebGL it says so instead of failing.
import * as THREE from '../vendor/three/three.module.js'; // copied by scripts/build-web.sh
import { OrbitControls } from '../vendor/three/OrbitControls.js'; // copied (import rewritten) by scripts/build-web.sh

const kShoulderHeightM = 0.051;

function webglAvailable() {
  try {
    const c = document.createElement('canvas');
    return Boolean(c.getContext('webgl2') || c.getContext('webgl'));
  } catch {
    return false;
  }
}

function themeBackground() {
  const v = getComputedStyle(document.documentElement).getPropertyValue('--three-bg').trim();
  return v || '#f3f4f6';
}

export class ThreeView {
  constructor(root) {
    this.root = root;
    this.ok = webglAvailable();
    if (!this.ok) {
      root.innerHTML = '<p class="muted">The 3-D view needs WebGL, which this browser does not offer; the top view above shows the same.</p>';
      return;
    }
    this.renderer = new THREE.WebGLRenderer({ antialias: true });
    this.renderer.setPixelRatio(Math.min(2, window.devicePixelRatio || 1));
    root.appendChild(this.renderer.domElement);
    this.scene = new THREE.Scene();
    this.scene.background = new THREE.Color(themeBackground());
    matchMedia('(prefers-color-scheme: dark)').addEventListener('change', () => {
      this.scene.background = new THREE.Color(themeBackground());
      this.render();
    });
    this.camera = new THREE.PerspectiveCamera(40, 1.6, 0.01, 10);
    this.scene.add(new THREE.HemisphereLight(0xffffff, 0x8888aa, 2.2));
    const sun = new THREE.DirectionalLight(0xffffff, 1.5);
    sun.position.set(0.3, -0.5, 1);
    this.scene.add(sun);
    this.keys = new THREE.Group();
    this.arm = new THREE.Group();
    this.scene.add(this.keys, this.arm);
    this.keyMats = [];
    this.layout = null;
    const mat = new THREE.MeshStandardMaterial({ color: 0xfacc15, emissive: 0x886600 });
    this.object = new THREE.Mesh(new THREE.CylinderGeometry(0.008, 0.008, 0.006, 24), mat);
    this.object.rotation.x = Math.PI / 2;
    this.scene.add(this.object);
    this.linkMat = new THREE.MeshStandardMaterial({ color: 0x475569 });
    this.jointMat = new THREE.MeshStandardMaterial({ color: 0x1e293b });
    // Orbit (drag), zoom (wheel), pan (right drag); redraw on every change.
    this.controls = new OrbitControls(this.camera, this.renderer.domElement);
    this.controls.addEventListener('change', () => this.render());
    this.renderer.domElement.dataset.orbit = '1';
    new ResizeObserver(() => this.resize()).observe(root);
  }

  setLayout(layout) {
    if (!this.ok || layout === this.layout) return;
    this.layout = layout;
    this.keys.clear();
    this.keyMats = [];
    const table = new THREE.Mesh(new THREE.BoxGeometry(layout.width_m + 0.2, layout.height_m + 0.4, 0.01), new THREE.MeshStandardMaterial({ color: 0xa16207 }));
    table.position.set(layout.width_m / 2, layout.height_m / 2 - 0.1, -0.006);
    this.keys.add(table);
    for (const k of layout.keys) {
      const m = new THREE.MeshStandardMaterial({ color: k.row % 2 ? 0xe5e7eb : 0xffffff });
      const box = new THREE.Mesh(new THREE.BoxGeometry(k.x1_m - k.x0_m - 0.001, k.y1_m - k.y0_m - 0.001, 0.002), m);
      box.position.set((k.x0_m + k.x1_m) / 2, (k.y0_m + k.y1_m) / 2, 0);
      this.keys.add(box);
      this.keyMats.push(m);
    }
    this.resetView();
    this.resize();
  }

  /** The camera as at the start: in front of the keyboard, looking down at it. */
  resetView() {
    if (!this.ok || !this.layout) return;
    const cx = this.layout.width_m / 2;
    this.camera.up.set(0, 0, 1);
    this.camera.position.set(cx, -0.55, 0.42);
    this.controls.target.set(cx, this.layout.height_m / 2 - 0.05, 0);
    this.camera.lookAt(this.controls.target);
    this.controls.update();
    this.render();
  }

  /** Where the camera is, for the end-to-end test: [x, y, z]. */
  cameraPosition() {
    return this.ok ? this.camera.position.toArray() : null;
  }

  resize() {
    if (!this.ok) return;
    const w = this.root.clientWidth || 400;
    const h = Math.round(w * 0.55);
    this.renderer.setSize(w, h);
    this.camera.aspect = w / h;
    this.camera.updateProjectionMatrix();
    this.render();
  }

  update({ arm, lit, poly }) {
    if (!this.ok || !this.layout) return;
    const litSet = new Set((lit ?? []).map((l) => l.key));
    this.layout.keys.forEach((k, i) => this.keyMats[i].color.set(litSet.has(i) ? 0x22c55e : k.row % 2 ? 0xe5e7eb : 0xffffff));
    this.arm.clear();
    if (poly && poly.length >= 2) {
      const pts = poly.map((p, i) => new THREE.Vector3(p[0], p[1], i === poly.length - 1 ? 0.005 : kShoulderHeightM));
      for (let i = 0; i + 1 < pts.length; ++i) {
        const a = pts[i];
        const b = pts[i + 1];
        const len = a.distanceTo(b);
        const cyl = new THREE.Mesh(new THREE.CylinderGeometry(0.008, 0.008, len, 12), this.linkMat);
        cyl.position.copy(a).add(b).multiplyScalar(0.5);
        cyl.quaternion.setFromUnitVectors(new THREE.Vector3(0, 1, 0), b.clone().sub(a).normalize());
        this.arm.add(cyl);
        const j = new THREE.Mesh(new THREE.SphereGeometry(0.011, 16, 12), this.jointMat);
        j.position.copy(a);
        this.arm.add(j);
      }
    }
    const obj = arm?.object ?? arm?.fingertip;
    this.object.visible = Boolean(obj);
    if (obj) this.object.position.set(obj[0], obj[1], 0.004);
    // the text alternative of the view: what it shows, in words
    const sounding = (lit ?? []).map((l) => this.layout.keys[l.key]).filter(Boolean).map((k) => `${k.note} ${k.duration_s} s`);
    this.root.setAttribute('aria-label', `3-D view of the ${this.layout.name ?? ''} keyboard (${this.layout.keys.length} keys) and the arm${obj ? `; fingertip at (${(obj[0] * 100).toFixed(1)}, ${(obj[1] * 100).toFixed(1)}) cm` : ''}${sounding.length ? `; sounding ${sounding.join(', ')}` : ''}. Drag to orbit, wheel to zoom.`);
    this.render();
  }

  render() {
    if (this.ok && this.layout) this.renderer.render(this.scene, this.camera);
  }
}
