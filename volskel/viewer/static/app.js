// volskel viewer: the mesh, its predicted joints and bones, the granularity slider, a skinned pose preview.
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";

const $ = (id) => document.getElementById(id);
const canvas = $("view");
const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0x1d2127);
const camera = new THREE.PerspectiveCamera(40, 1, 0.01, 50);
camera.position.set(0.9, 0.8, 1.9);
const controls = new OrbitControls(camera, canvas);
controls.target.set(0, 0.45, 0);
scene.add(new THREE.HemisphereLight(0xffffff, 0x334455, 2.2));
const sun = new THREE.DirectionalLight(0xffffff, 1.5);
sun.position.set(2, 3, 2);
scene.add(sun);
scene.add(new THREE.GridHelper(2, 20, 0x445566, 0x2a323c));

const state = { id: null, model: null, joints: null, mesh: null, overlay: null, skinned: null, bones: null, selected: -1,
                mixer: null };
const clock = new THREE.Clock();
const gFromSlider = (v) => (v <= 0 ? 0 : 0.002 * Math.pow(10, (v / 100) * 2.5)); // 0.002 .. ~0.63, log scale
const sliderFromG = (g) => Math.round((Math.log10(g / 0.002) / 2.5) * 100);

function resize() {
  const w = window.innerWidth, h = window.innerHeight;
  renderer.setSize(w, h, false);
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
}
window.addEventListener("resize", resize);
resize();

function showError(msg) { $("error").textContent = msg || ""; }
function status(msg) { $("status").textContent = msg || ""; }

let token = "";  // the server's token, from /api/config: every other API call must carry it
async function api(path, opts = {}) {
  const r = await fetch(path, { ...opts, headers: { ...(opts.headers || {}), "X-Volskel-Token": token } });
  const type = r.headers.get("content-type") || "";
  if (!type.includes("json")) { if (!r.ok) throw new Error(`${r.status} ${r.statusText}`); return r; }
  const body = await r.json();
  if (!r.ok || body.error) throw new Error(body.error || `${r.status} ${r.statusText}`);
  return body;
}

function stopMotion() {
  if (state.mixer) { state.mixer.stopAllAction(); state.mixer = null; }
  $("walk").textContent = "play walk";
}

function clearModel() {
  stopMotion();
  for (const o of [state.mesh, state.overlay, state.skinned]) if (o) scene.remove(o);
  state.mesh = state.overlay = state.skinned = state.bones = null;
  $("pose").disabled = $("reset").disabled = $("walk").disabled = true;
  $("joint-panel").hidden = true;
}

function showMesh(model) {
  clearModel();
  const geo = new THREE.BufferGeometry();
  geo.setAttribute("position", new THREE.Float32BufferAttribute(model.positions, 3));
  geo.setIndex(model.indices);
  geo.computeVertexNormals();
  const mat = new THREE.MeshStandardMaterial({ color: 0xb8bec8, transparent: true, opacity: 0.45, side: THREE.DoubleSide, depthWrite: false });
  state.mesh = new THREE.Mesh(geo, mat);
  scene.add(state.mesh);
  state.model = model;
}

function showJoints(j) {
  if (state.overlay) scene.remove(state.overlay);
  const group = new THREE.Group();
  const pos = j.positions;
  const sphere = new THREE.SphereGeometry(0.008, 12, 8);
  const jointMat = new THREE.MeshBasicMaterial({ color: 0x3fa7ff, depthTest: false });
  const points = [];
  j.names.forEach((name, i) => {
    const m = new THREE.Mesh(sphere, jointMat.clone());
    m.position.set(pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]);
    m.userData.joint = i;
    m.renderOrder = 2;
    group.add(m);
    const p = j.parents[i];
    if (p >= 0) points.push(pos[3 * p], pos[3 * p + 1], pos[3 * p + 2], pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]);
  });
  const lg = new THREE.BufferGeometry();
  lg.setAttribute("position", new THREE.Float32BufferAttribute(points, 3));
  const lines = new THREE.LineSegments(lg, new THREE.LineBasicMaterial({ color: 0xffc247, depthTest: false }));
  lines.renderOrder = 1;
  group.add(lines);
  scene.add(group);
  state.overlay = group;
  state.joints = j;
  $("joint-count").textContent = String(j.count);
  $("timing").textContent = `(network ${j.seconds.network ?? "?"} s, extraction ${j.seconds.extraction ?? "?"} s)`;
  $("pose").disabled = false;
  $("walk").disabled = false;
  $("download").disabled = false;
}

function granularity() { return gFromSlider(Number($("granularity").value)); }

let pending = 0;
async function updateSkeleton() {
  if (!state.id) return;
  const g = granularity();
  $("g-value").textContent = g.toFixed(3);
  const ticket = ++pending;
  try {
    status("predicting…");
    const j = await api(`/api/predict?id=${state.id}&g=${g}`);
    if (ticket !== pending) return;
    if (state.skinned) { stopMotion(); scene.remove(state.skinned); state.skinned = null; state.mesh.visible = true; $("joint-panel").hidden = true; }
    showJoints(j);
    showError("");
    status("");
  } catch (e) { showError(e.message); status(""); }
}

async function openModel(id) {
  state.id = id;
  const model = await api(`/api/model?id=${id}`);
  $("name").textContent = model.name + (model.symmetric ? " (symmetric)" : "");
  showMesh(model);
  await updateSkeleton();
}

async function upload(file) {
  showError("");
  status(`uploading ${file.name}…`);
  const form = new FormData();
  form.append("mesh", file);
  try {
    const r = await api("/api/upload", { method: "POST", body: form });
    status("computing features…");
    await openModel(r.id);
  } catch (e) { showError(e.message); status(""); }
}

// --- pose preview: a SkinnedMesh with the predicted skeleton and geodesic weights
async function posePreview() {
  if (!state.joints) return;
  try {
    status("skinning…");
    const s = await api(`/api/skin?id=${state.id}&g=${granularity()}`);
    const j = state.joints, pos = j.positions;
    const bones = j.names.map((name) => { const b = new THREE.Bone(); b.name = THREE.PropertyBinding.sanitizeNodeName(name); return b; });
    let root = null;
    j.parents.forEach((p, i) => {
      const x = pos[3 * i], y = pos[3 * i + 1], z = pos[3 * i + 2];
      if (p >= 0) { bones[p].add(bones[i]); bones[i].position.set(x - pos[3 * p], y - pos[3 * p + 1], z - pos[3 * p + 2]); }
      else { root = bones[i]; bones[i].position.set(x, y, z); }
    });
    const geo = state.mesh.geometry.clone();
    geo.setAttribute("skinIndex", new THREE.Uint16BufferAttribute(s.skin_index, 4));
    geo.setAttribute("skinWeight", new THREE.Float32BufferAttribute(s.skin_weight, 4));
    const mat = new THREE.MeshStandardMaterial({ color: 0xd0c4b0, side: THREE.DoubleSide });
    const sk = new THREE.SkinnedMesh(geo, mat);
    sk.add(root);
    sk.bind(new THREE.Skeleton(bones));
    if (state.skinned) { stopMotion(); scene.remove(state.skinned); }
    scene.add(sk);
    state.skinned = sk;
    state.bones = bones;
    state.mesh.visible = false;
    $("reset").disabled = false;
    status("click a joint, then turn it");
  } catch (e) { showError(e.message); status(""); }
}

function selectJoint(i) {
  state.selected = i;
  $("joint-panel").hidden = i < 0 || !state.bones;
  if (i < 0) return;
  $("joint-name").textContent = state.joints.names[i];
  const r = state.bones ? state.bones[i].rotation : { x: 0, y: 0, z: 0 };
  $("rx").value = THREE.MathUtils.radToDeg(r.x); $("ry").value = THREE.MathUtils.radToDeg(r.y); $("rz").value = THREE.MathUtils.radToDeg(r.z);
  state.overlay.children.forEach((c) => { if (c.userData.joint !== undefined) c.material.color.set(c.userData.joint === i ? 0xff5252 : 0x3fa7ff); });
}

for (const axis of ["x", "y", "z"]) {
  $(`r${axis}`).addEventListener("input", (e) => {
    if (state.selected < 0 || !state.bones) return;
    state.bones[state.selected].rotation[axis] = THREE.MathUtils.degToRad(Number(e.target.value));
  });
}
// --- the walk: volskel's own motion retargeted onto the predicted humanoid, played on the skinned mesh
async function playWalk() {
  if (state.mixer) { stopMotion(); $("reset").click(); return; }
  try {
    if (!state.skinned) await posePreview();
    if (!state.skinned) return;
    status("retargeting the walk…");
    const m = await api(`/api/motion?id=${state.id}&g=${granularity()}`);
    const times = Array.from({ length: m.frames }, (_, f) => f * m.frame_time);
    const J = m.names.length, tracks = [];
    state.bones.forEach((bone, j) => {
      const q = [];
      for (let f = 0; f < m.frames; f++) for (let k = 0; k < 4; k++) q.push(m.quaternions[4 * (f * J + j) + k]);
      tracks.push(new THREE.QuaternionKeyframeTrack(`${bone.name}.quaternion`, times, q));
    });
    // the walk moves forward: the viewer plays it on the spot, around the root's mean position
    const rp = m.root_positions, n = m.frames, mean = [0, 1, 2].map((k) => rp.filter((_, i) => i % 3 === k).reduce((a, b) => a + b, 0) / n);
    const root = state.bones[m.root], rest = state.joints.positions;
    const local = rp.map((v, i) => (i % 3 === 1 ? v : v - mean[i % 3] + rest[3 * m.root + (i % 3)]));
    tracks.push(new THREE.VectorKeyframeTrack(`${root.name}.position`, times, local));
    state.mixer = new THREE.AnimationMixer(state.skinned);
    state.mixer.clipAction(new THREE.AnimationClip("walk", -1, tracks)).play();
    clock.getDelta();
    $("walk").textContent = "stop walk";
    status("");
  } catch (e) { showError(e.message); status(""); }
}
$("walk").addEventListener("click", playWalk);

$("reset").addEventListener("click", () => { stopMotion(); (state.bones || []).forEach((b) => b.rotation.set(0, 0, 0)); selectJoint(state.selected); });
$("pose").addEventListener("click", posePreview);

const raycaster = new THREE.Raycaster();
canvas.addEventListener("click", (e) => {
  if (!state.overlay) return;
  const ndc = new THREE.Vector2((e.clientX / window.innerWidth) * 2 - 1, -(e.clientY / window.innerHeight) * 2 + 1);
  raycaster.setFromCamera(ndc, camera);
  const hits = raycaster.intersectObjects(state.overlay.children.filter((c) => c.userData.joint !== undefined));
  if (hits.length) selectJoint(hits[0].object.userData.joint);
});

let timer = null;
$("granularity").addEventListener("input", () => {
  $("g-value").textContent = granularity().toFixed(3);
  clearTimeout(timer);
  timer = setTimeout(updateSkeleton, 150);
});
$("download").addEventListener("click", () => {
  if (!state.id) return;
  const a = document.createElement("a");
  a.href = `/api/glb?id=${state.id}&g=${granularity()}&token=${encodeURIComponent(token)}`;
  a.download = "";
  document.body.appendChild(a);
  a.click();
  a.remove();
});
$("file").addEventListener("change", (e) => { if (e.target.files[0]) upload(e.target.files[0]); });
window.addEventListener("dragover", (e) => { e.preventDefault(); $("drop").hidden = false; });
window.addEventListener("dragleave", () => { $("drop").hidden = true; });
window.addEventListener("drop", (e) => {
  e.preventDefault();
  $("drop").hidden = true;
  if (e.dataTransfer.files[0]) upload(e.dataTransfer.files[0]);
});

function loop() {
  // keep the overlay joints on the posed bones
  if (state.bones && state.overlay) {
    const v = new THREE.Vector3();
    state.overlay.children.forEach((c) => { if (c.userData.joint !== undefined) c.position.copy(state.bones[c.userData.joint].getWorldPosition(v)); });
  }
  if (state.mixer) state.mixer.update(clock.getDelta());
  controls.update();
  renderer.render(scene, camera);
  requestAnimationFrame(loop);
}
loop();

(async () => {
  try {
    const cfg = await api("/api/config");
    token = cfg.token;
    $("granularity").value = sliderFromG(0.02);
    $("g-value").textContent = granularity().toFixed(3);
    if (cfg.initial) await openModel(cfg.initial);
  } catch (e) { showError(e.message); }
})();
window.volskel = state; // for tests and the console
state.THREE = THREE;
