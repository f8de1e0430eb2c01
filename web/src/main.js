// The review player: the shot's head (glTF) posed at the frame the audio clock is on.
import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";
import { RoomEnvironment } from "three/addons/environments/RoomEnvironment.js";
import { drawLanes, laneFrameAt } from "./lanes.js";
import { connectLive } from "./live.js";
import { NO_RANGES, notice, notices, servesRanges } from "./notice.js";
import { Take } from "./timeline.js";
import "./style.css";

const $ = (id) => document.getElementById(id);
const canvas = $("picture");
const audio = $("audio");
const scrub = $("scrub");

const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(1);
renderer.outputColorSpace = THREE.SRGBColorSpace;
renderer.toneMapping = THREE.NeutralToneMapping;
const scene = new THREE.Scene();
scene.background = new THREE.Color(0x2a2c31);
scene.environment = new THREE.PMREMGenerator(renderer).fromScene(new RoomEnvironment(), 0.04).texture;
const key = new THREE.DirectionalLight(0xffffff, 1.6);
key.position.set(0.4, 0.6, 1.0);
scene.add(key);

const state = { shot: null, frame: -1, mixer: null, meshes: [], camera: null, playing: false,
                mode: "shot", live: null, liveFrames: 0, liveLog: [], bones: {} };

function resize() {
  const width = canvas.clientWidth, height = canvas.clientHeight;
  if (canvas.width !== width || canvas.height !== height) renderer.setSize(width, height, false);
  if (state.camera) {
    state.camera.aspect = width / height;
    state.camera.updateProjectionMatrix();
  }
}

function render() {
  resize();
  if (state.camera) renderer.render(scene, state.camera);
}

function frameCount() { return state.shot ? state.shot.frames.length : 0; }

// The take the lanes, slider and phoneme row show (the shot's, or the live stream's) and the hover.
const timeline = { shot: null, take: null, hover: null, drawn: null };

function drawTimeline(index) {
  timeline.drawn = drawLanes($("lanes"), timeline.take, index, timeline.hover);
  return timeline.drawn;
}

// Frame i holds over [i/fps, (i+1)/fps): STEP keys, sampled at the middle to be exact.
function showFrame(index) {
  const shot = state.shot;
  const i = Math.max(0, Math.min(frameCount() - 1, index));
  state.frame = i;
  if (state.mixer) state.mixer.setTime((i + 0.5) / shot.fps.value);
  const row = shot.frames[i];
  $("frame").textContent = String(row.frame);
  $("phoneme").textContent = row.phoneme || "(pause)";
  $("time").textContent = `${row.time.toFixed(3)} s`;
  scrub.value = String(i);
  drawTimeline(i);
  render();
}

function frameOfAudio() {
  const t = audio.currentTime + (state.shot.audio ? state.shot.audio.offset : 0);
  return Math.floor(t * state.shot.fps.value + 1e-6);
}

function seek(index) {
  const i = Math.max(0, Math.min(frameCount() - 1, index));
  if (state.shot.audio) {
    audio.currentTime = Math.max(0, (i + 0.5) / state.shot.fps.value - state.shot.audio.offset);
  }
  showFrame(i);
}

async function play() {
  if (state.mode !== "shot") return;
  if (state.frame >= frameCount() - 1) seek(0);
  state.playing = true;
  $("play").textContent = "pause";
  if (state.shot.audio) await audio.play();
  else state.clockStart = performance.now() / 1000 - (state.frame + 0.5) / state.shot.fps.value;
}

function pause() {
  const wasPlaying = state.playing;
  state.playing = false;
  $("play").textContent = "play";
  audio.pause();
  if (wasPlaying && state.shot.audio) showFrame(frameOfAudio());  // the picture stops where the sound did
}

function tick() {
  if (state.playing && state.mode === "shot") {
    const i = state.shot.audio ? frameOfAudio()
      : Math.floor((performance.now() / 1000 - state.clockStart) * state.shot.fps.value);
    if (i >= frameCount() || (state.shot.audio && audio.ended)) {
      pause();
      showFrame(frameCount() - 1);
    } else if (i !== state.frame) {
      const audioTime = audio.currentTime;
      const began = performance.now();
      showFrame(i);
      state.lastShown = { frame: i, audioTime, drawMs: performance.now() - began };
    }
  }
  requestAnimationFrame(tick);
}

function shotCamera(gltf, root) {
  const box = new THREE.Box3().setFromObject(root);
  const centre = box.getCenter(new THREE.Vector3());
  let camera = gltf.cameras && gltf.cameras[0];
  if (!camera) {
    const size = box.getSize(new THREE.Vector3());
    camera = new THREE.PerspectiveCamera(20, 4 / 3, 0.01, 100);
    camera.position.set(centre.x, centre.y, box.max.z + size.y * 2.8);
  }
  camera.updateMatrixWorld(true);
  const position = camera.getWorldPosition(new THREE.Vector3());
  const forward = camera.getWorldDirection(new THREE.Vector3());
  const target = position.clone().add(forward.multiplyScalar(position.distanceTo(centre)));
  const free = new THREE.PerspectiveCamera(camera.fov || 20, 4 / 3, camera.near || 0.01, camera.far || 100);
  free.position.copy(position);
  free.quaternion.copy(camera.getWorldQuaternion(new THREE.Quaternion()));
  const controls = new OrbitControls(free, canvas);
  controls.target.copy(target);
  controls.update();
  controls.addEventListener("change", render);
  return free;
}

// Each glTF mesh's morph-target influences by target name (every primitive of a mesh alike).
function influences() {
  const out = {};
  for (const { name, object } of state.meshes) {
    const byName = {};
    for (const [target, k] of Object.entries(object.morphTargetDictionary)) {
      byName[target] = object.morphTargetInfluences[k];
    }
    if (!out[name]) out[name] = byName;
  }
  return out;
}

// A live frame's AU weights as the head's shape weights: through the gains the shot was made
// with (frames.json "live": an ARKit-named head, a mapping, DivisemeActionUnitAPI), each
// shape the sum of AU x gain clipped to [0, 1] as the shot's writer does; without them, the
// morph targets named as the AUs.
function shapeWeights(weights) {
  const targets = state.shot.live && state.shot.live.targets;
  if (!targets) return weights;
  const out = {};
  for (const [shape, pairs] of Object.entries(targets)) {
    let sum = 0;
    for (const [au, gain] of pairs) sum += (weights[au] ?? 0) * gain;
    out[shape] = Math.min(1, Math.max(0, sum));
  }
  return out;
}

function setWeights(shapes) {
  for (const { object } of state.meshes) {
    for (const [target, k] of Object.entries(object.morphTargetDictionary)) {
      object.morphTargetInfluences[k] = shapes[target] ?? 0;
    }
  }
  render();
}

// Streamed joint rotations (USD: q_rest * q_motion, the motion in the joint's rest frame),
// carried into glTF space by the stage's rotation and put on each bone's rest rotation.
function setJoints(joints) {
  const skeleton = state.shot.skeleton || {};
  if (!joints || !skeleton.rest_rotations) return;
  const axis = new THREE.Quaternion(...skeleton.axis);
  const back = axis.clone().invert();
  const renamed = (state.shot.live && state.shot.live.joints) || {};
  for (const [name, q] of Object.entries(joints)) {
    const key = renamed[name] || name.split("/").pop();
    const bone = state.bones[key];
    const rest = skeleton.rest_rotations[key];
    if (!bone || !rest) continue;
    const motion = axis.clone().multiply(new THREE.Quaternion(...q)).multiply(back);
    bone.quaternion.copy(new THREE.Quaternion(...rest).multiply(motion));
  }
}

function bones() {
  return Object.fromEntries(Object.entries(state.bones).map(([name, b]) => [name, b.quaternion.toArray()]));
}

// A glTF-space point (metres) in the picture's CSS pixels from its top-left corner.
function project(x, y, z) {
  const v = new THREE.Vector3(x, y, z).project(state.camera);
  return [(v.x + 1) / 2 * canvas.clientWidth, (1 - v.y) / 2 * canvas.clientHeight];
}

async function load() {
  const shot = await (await fetch("./frames.json")).json();
  state.shot = shot;
  timeline.shot = timeline.take = Take.ofShot(shot);
  document.title = `${shot.shot} - diviseme review`;
  $("title").textContent = `${shot.shot}  (${shot.fps.label} fps, frames ${shot.frames[0].frame}-${shot.frames.at(-1).frame})`;
  $("text").textContent = shot.text || "";
  scrub.max = String(frameCount() - 1);
  const gltf = await new GLTFLoader().loadAsync(`./${shot.glb}`);
  scene.add(gltf.scene);
  gltf.scene.traverse((object) => {
    if (object.morphTargetInfluences && object.morphTargetDictionary) {
      const link = gltf.parser.associations.get(object);
      const name = link && link.meshes !== undefined ? gltf.parser.json.meshes[link.meshes].name : object.name;
      state.meshes.push({ name, object });
    }
    if (object.isBone) state.bones[object.name] = object;
    if (object.isMesh) object.frustumCulled = false;  // skinned bounds follow the rest pose
  });
  if (gltf.animations.length) {
    state.mixer = new THREE.AnimationMixer(gltf.scene);
    state.mixer.clipAction(gltf.animations[0]).play();
  }
  state.camera = shotCamera(gltf, gltf.scene);
  if (shot.audio) {
    audio.src = `./${shot.audio.file}`;
    await new Promise((resolve, reject) => {
      audio.addEventListener("loadedmetadata", resolve, { once: true });
      audio.addEventListener("error", () => reject(new Error(`audio ${shot.audio.file} cannot be played`)), { once: true });
      audio.load();
    });
    if (!(await servesRanges(audio.src))) notice($("notice"), NO_RANGES);
  }
  $("status").textContent = "";
  showFrame(0);
}

function wire() {
  $("play").addEventListener("click", () => (state.playing ? pause() : play()));
  scrub.addEventListener("input", () => seek(Number(scrub.value)));
  $("lanes").addEventListener("click", (event) => {
    if (state.mode === "shot") seek(laneFrameAt($("lanes"), timeline.take, event));
  });
  // the phoneme under the pointer is shown whether or not its label fits the row
  $("lanes").addEventListener("mousemove", (event) => {
    timeline.hover = laneFrameAt($("lanes"), timeline.take, event);
    drawTimeline(state.mode === "shot" ? state.frame : Number(scrub.value));
  });
  $("lanes").addEventListener("mouseleave", () => {
    timeline.hover = null;
    drawTimeline(state.mode === "shot" ? state.frame : Number(scrub.value));
  });
  window.addEventListener("keydown", (event) => {
    if (event.target instanceof HTMLInputElement && event.target.type === "text") return;
    if (event.code === "Space") { event.preventDefault(); state.playing ? pause() : play(); }
    if (state.mode !== "shot") return;  // live: the stream picks the frame
    if (event.code === "ArrowRight") seek(state.frame + 1);
    if (event.code === "ArrowLeft") seek(state.frame - 1);
  });
  window.addEventListener("resize", render);
  $("live-connect").addEventListener("click", () => startLive(false));
  $("live-mic").addEventListener("click", () => startLive(true));
  function startLive(microphone) {
    if (state.live) { state.live.close(); return; }
    pause();
    state.mode = "live";
    state.liveFrames = 0;
    state.liveLog = [];
    timeline.take = Take.live();
    scrub.disabled = true;
    state.live = connectLive($("live-url").value, $("live-text").value, {
      status: (text) => { $("live-status").textContent = text; },
      received: (message) => { timeline.take.addMessage(message); },
      frame: (message) => {
        state.liveFrames += 1;
        state.lastLive = message;
        setJoints(message.joints);
        const shapes = shapeWeights(message.weights);
        setWeights(shapes);
        // what the head shows against what the frame says, per shown frame (read by the tests)
        let error = 0;
        let posed = 0;
        for (const [mesh, byName] of Object.entries(influences())) {
          for (const [target, value] of Object.entries(byName)) {
            if (target in shapes) error = Math.max(error, Math.abs(value - shapes[target]));
            posed = Math.max(posed, value);
          }
        }
        $("frame").textContent = String(message.frame);
        $("phoneme").textContent = message.phoneme || "(pause)";
        $("time").textContent = `${Number(message.time).toFixed(3)} s`;
        // a provisional frame is not on the timeline (it holds final frames): its last row
        const found = timeline.take.indexOfFrame(message.frame);
        const index = found >= 0 ? found : timeline.take.frames.length - 1;
        scrub.max = String(timeline.take.frames.length - 1);
        scrub.value = String(index);
        const drawn = drawTimeline(index);
        state.liveLog.push({ frame: message.frame, provisional: Boolean(message.provisional), peak: Math.max(0, ...Object.values(message.weights)),
                             posed, error, shapes, weights: message.weights,
                             timeline: timelineState(drawn, index) });
      },
      closed: () => {
        state.live = null;
        state.mode = "shot";
        timeline.take = timeline.shot;
        scrub.disabled = false;
        scrub.max = String(frameCount() - 1);
        $("live-connect").textContent = "connect";
        $("live-mic").textContent = "speak into the microphone";
        showFrame(state.frame);
      },
    }, { microphone });
    $(microphone ? "live-mic" : "live-connect").textContent = "disconnect";
  }
}

// What the lanes, the slider and the phoneme row show now (read by the tests): the take's
// row at the playhead, the slider's position and the playhead's colour on the lanes.
function timelineState(drawn, index) {
  const row = timeline.take.frames[index];
  const lanes = $("lanes");
  const x = Math.floor(drawn.playheadX);  // a column wholly inside the 2 px playhead
  const pixel = lanes.getContext("2d", { willReadFrequently: true }).getImageData(Math.min(x, lanes.width - 1), 1, 1, 1).data;
  return { kind: timeline.take.kind, index, frames: drawn.frames, channels: drawn.channels,
           row: row ? { frame: row.frame, phoneme: row.phoneme,
                        weights: Object.fromEntries(timeline.take.channels.map((c, k) => [c, row.weights[k]])) } : null,
           slider: { value: Number(scrub.value), max: Number(scrub.max), disabled: scrub.disabled },
           playhead: [pixel[0], pixel[1], pixel[2]], labels: drawn.labels.length, hidden: drawn.hidden };
}

// What the tests (and a curious reviewer in the console) can read and drive.
window.diviseme = {
  ready: null,
  get frame() { return state.frame; },
  get mode() { return state.mode; },
  get liveFrames() { return state.liveFrames; },
  get lastLive() { return state.lastLive; },
  get liveLog() { return state.liveLog; },
  liveCounts: () => (state.live ? state.live.counts() : null),
  get shot() { return state.shot; },
  get lastShown() { return state.lastShown; },
  audioTime: () => audio.currentTime,
  timeline: () => ({ ...timeline.drawn, state: timelineState(timeline.drawn, Number(scrub.value)) }),
  hover: (index) => { timeline.hover = index; return drawTimeline(Number(scrub.value)); },
  notices,
  frameOfAudio,
  seek, play, pause, influences, bones, project, render,
};
wire();
window.diviseme.ready = load().then(() => { requestAnimationFrame(tick); return true; }, (error) => {
  $("status").textContent = `cannot load the shot: ${error.message}`;
  throw error;
});
