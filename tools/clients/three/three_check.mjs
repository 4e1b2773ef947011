#!/usr/bin/env node
// Plays a tessera glTF export (.glb) with three.js in Node, the way a three.js app does, and
// checks the cells' world poses against expected values.
//
// usage: node tools/clients/three/three_check.mjs --gltf FILE.glb --expected EXPECTED.json
//                                                 [--loop once|repeat]
//
// EXPECTED.json:
//   {"fps": 60.0, "first_frame": 1, "last_frame": 80,
//    "samples": [{"frame": 1, "time": 0.0}, ...],            time: glTF animation seconds
//    "cells": [{"name": "cell_00012", "poses": [[tx,ty,tz,qx,qy,qz,qw], ...one per sample]}],
//    "hidden": optional [["cell_00012", sample index], ...],
//    "volumes": optional [{"name": "cell_00012", "sample": sample index, "volume": m^3}, ...]}
// A pose maps the cell's mesh-local points to world space in glTF's frame (metres, +Y up).
//
// The player: GLTFLoader.parse on the file's bytes, an AnimationMixer on the loaded scene,
// mixer.clipAction(clip).play(), then per sample mixer.setTime(time) and
// scene.updateMatrixWorld(true); each expected cell is found with scene.getObjectByName and
// its matrixWorld decomposed.
//
// --loop: `once` (default) sets the action to LoopOnce with clampWhenFinished and resets it
// before each sample, so that a sample at the clip's end shows the last keys. `repeat` keeps
// three.js's default (LoopRepeat), under which a time >= clip.duration wraps to
// time % duration: a sample exactly at the end then shows the pose at time 0.
//
// Checks: every name found; position within 1e-4 m and rotation within 0.01 degrees at each
// sample, and unit world scale; for a listed volume, the volume of the object's mesh as
// three.js poses its vertices at that sample (Mesh.getVertexPosition: the morph targets at
// the animated weights) within a relative 1e-3 of the expected one; for a listed hidden (cell, sample) the world scale is ~0 or
// the object (or an ancestor) is invisible instead; clip.duration covers the last sample.
// Prints one JSON report on stdout; exit 0 if all checks pass, 1 on any failure, 2 on a usage
// or setup error (three not installed, unreadable files).

import { existsSync, readFileSync } from 'node:fs';
import { createRequire } from 'node:module';
import { performance } from 'node:perf_hooks';
import { fileURLToPath } from 'node:url';
import { dirname, join } from 'node:path';

const POSITION_TOL_M = 1e-4;
const ROTATION_TOL_DEG = 0.01;
const SCALE_TOL = 1e-4; // visible cells: |world scale - 1|
const HIDDEN_SCALE_TOL = 1e-6; // hidden cells: world scale below this
const TIME_TOL_S = 1e-6; // f32 key times against decimal sample times
const VOLUME_TOL = 1e-3; // relative
const MAX_FAILURES = 10;
const MAX_MISSING = 10;

const HERE = dirname(fileURLToPath(import.meta.url));

function die(message) {
  process.stderr.write(`three_check: ${message}\n`);
  process.exit(2);
}

function parseArgs(argv) {
  const args = { loop: 'once' };
  for (let i = 0; i < argv.length; i++) {
    const a = argv[i];
    const value = () => {
      if (i + 1 >= argv.length) die(`${a} needs a value`);
      return argv[++i];
    };
    if (a === '--gltf') args.gltf = value();
    else if (a === '--expected') args.expected = value();
    else if (a === '--loop') args.loop = value();
    else if (a === '-h' || a === '--help') {
      process.stdout.write(
        'usage: node tools/clients/three/three_check.mjs --gltf FILE.glb ' +
          '--expected EXPECTED.json [--loop once|repeat]\n',
      );
      process.exit(0);
    } else die(`unknown argument ${a}`);
  }
  if (!args.gltf || !args.expected) die('usage: --gltf FILE.glb --expected EXPECTED.json');
  if (args.loop !== 'once' && args.loop !== 'repeat') die('--loop must be once or repeat');
  return args;
}

async function importThree() {
  try {
    const THREE = await import('three');
    const { GLTFLoader } = await import('three/addons/loaders/GLTFLoader.js');
    return { THREE, GLTFLoader };
  } catch (e) {
    if (e && (e.code === 'ERR_MODULE_NOT_FOUND' || e.code === 'MODULE_NOT_FOUND')) {
      die(`three.js is not installed; run \`npm ci\` in ${HERE} (${e.message.split('\n')[0]})`);
    }
    throw e;
  }
}

function readExpected(path) {
  let exp;
  try {
    exp = JSON.parse(readFileSync(path, 'utf8'));
  } catch (e) {
    die(`cannot read ${path}: ${e.message}`);
  }
  if (!Array.isArray(exp.samples) || exp.samples.length === 0) die('expected: no samples');
  if (!Array.isArray(exp.cells)) die('expected: no cells');
  for (const [i, s] of exp.samples.entries()) {
    if (!Number.isFinite(s.time)) die(`expected: sample ${i} has no finite time`);
  }
  for (const c of exp.cells) {
    if (typeof c.name !== 'string') die('expected: a cell without a name');
    if (!Array.isArray(c.poses) || c.poses.length !== exp.samples.length) {
      die(`expected: ${c.name} has ${c.poses?.length} poses for ${exp.samples.length} samples`);
    }
    for (const p of c.poses) {
      if (!Array.isArray(p) || p.length !== 7 || !p.every(Number.isFinite)) {
        die(`expected: ${c.name} has a pose that is not 7 finite numbers`);
      }
    }
  }
  const hidden = new Set();
  for (const h of exp.hidden ?? []) {
    if (!Array.isArray(h) || typeof h[0] !== 'string' || !Number.isInteger(h[1])) {
      die('expected: hidden entries must be [cell name, sample index]');
    }
    if (h[1] < 0 || h[1] >= exp.samples.length) die(`expected: hidden ${h} has no such sample`);
    hidden.add(`${h[0]}\u0000${h[1]}`);
  }
  for (const v of exp.volumes ?? []) {
    if (typeof v.name !== 'string' || !Number.isInteger(v.sample) || !Number.isFinite(v.volume)) {
      die('expected: volumes entries must be {name, sample, volume}');
    }
    if (v.sample < 0 || v.sample >= exp.samples.length) die(`expected: volume of ${v.name} has no such sample`);
  }
  return { exp, hidden };
}

/** The volume of `mesh`'s triangles with its vertices as three.js poses them now (morph
 * targets at their current influences), in the mesh's own frame. */
function meshVolume(THREE, mesh) {
  const geometry = mesh.geometry;
  const index = geometry.index;
  const count = index ? index.count : geometry.attributes.position.count;
  const at = (k) => (index ? index.getX(k) : k);
  const [a, b, c] = [new THREE.Vector3(), new THREE.Vector3(), new THREE.Vector3()];
  let volume = 0;
  for (let k = 0; k + 2 < count; k += 3) {
    mesh.getVertexPosition(at(k), a);
    mesh.getVertexPosition(at(k + 1), b);
    mesh.getVertexPosition(at(k + 2), c);
    volume += a.dot(b.cross(c)) / 6;
  }
  return volume;
}

function loadGltf(GLTFLoader, bytes) {
  return new Promise((resolve, reject) => {
    new GLTFLoader().parse(bytes, '', resolve, reject);
  });
}

/** Angle in degrees between the rotations of two unit quaternions (sign-insensitive). */
function rotationAngleDeg(q, e) {
  // e^-1 * q; angle = 2 atan2(|v|, |w|), well conditioned for small angles.
  const [ex, ey, ez, ew] = e;
  const n = Math.hypot(ex, ey, ez, ew);
  const [ax, ay, az, aw] = [-ex / n, -ey / n, -ez / n, ew / n]; // conjugate of normalised e
  const { x: bx, y: by, z: bz, w: bw } = q;
  const x = aw * bx + ax * bw + ay * bz - az * by;
  const y = aw * by - ax * bz + ay * bw + az * bx;
  const z = aw * bz + ax * by - ay * bx + az * bw;
  const w = aw * bw - ax * bx - ay * by - az * bz;
  return (2 * Math.atan2(Math.hypot(x, y, z), Math.abs(w)) * 180) / Math.PI;
}

/** The larger of two deviations, NaN winning. */
function worst(a, b) {
  return Number.isNaN(a) || Number.isNaN(b) ? NaN : Math.max(a, b);
}

/** The version of the `three` package that `import('three')` resolves to. */
function threeVersion(THREE) {
  try {
    const entry = createRequire(import.meta.url).resolve('three');
    let dir = dirname(entry);
    for (let i = 0; i < 4; i++, dir = dirname(dir)) {
      const p = join(dir, 'package.json');
      if (existsSync(p)) {
        const pkg = JSON.parse(readFileSync(p, 'utf8'));
        if (pkg.name === 'three') return pkg.version;
      }
    }
  } catch {
    // fall through
  }
  return `r${THREE.REVISION}`;
}

function visibleInWorld(obj) {
  for (let o = obj; o; o = o.parent) if (!o.visible) return false;
  return true;
}

async function main() {
  const args = parseArgs(process.argv.slice(2));
  const { THREE, GLTFLoader } = await importThree();
  const { exp, hidden } = readExpected(args.expected);

  // Every failure is counted; only the first MAX_FAILURES lines are kept.
  const failures = [];
  let failureCount = 0;
  let poseFailureCount = 0;
  const fail = (line) => {
    failureCount++;
    if (failures.length < MAX_FAILURES) failures.push(line);
  };

  const t0 = performance.now();
  let file;
  try {
    file = readFileSync(args.gltf);
  } catch (e) {
    die(`cannot read ${args.gltf}: ${e.message}`);
  }
  const bytes = file.buffer.slice(file.byteOffset, file.byteOffset + file.byteLength);
  let gltf;
  try {
    gltf = await loadGltf(GLTFLoader, bytes);
  } catch (e) {
    fail(`GLTFLoader.parse failed: ${e?.message ?? e}`);
  }
  const loadSeconds = (performance.now() - t0) / 1000;

  const report = {
    three: threeVersion(THREE),
    load_seconds: Number(loadSeconds.toFixed(3)),
    loop: args.loop,
    clip_duration: null,
    samples: exp.samples.length,
    cells: exp.cells.length,
    missing_names: [],
    worst_position_m: 0,
    worst_rotation_deg: 0,
    failures: [],
  };

  if (gltf) {
    const scene = gltf.scene;
    // tessera's scene extras {fps, frames}, shown for comparison with EXPECTED's (not checked).
    const extras = scene.userData ?? {};
    if (Array.isArray(extras.frames) && extras.frames.length > 0) {
      report.scene_extras = {
        fps: extras.fps ?? null,
        first_frame: extras.frames[0],
        last_frame: extras.frames[extras.frames.length - 1],
        frames: extras.frames.length,
      };
    }
    const clips = gltf.animations;
    let clip = null;
    if (clips.length === 0) fail('the file has no animation');
    else clip = clips.find((c) => c.name === 'simulation') ?? clips[0];
    if (clip) {
      report.clip_duration = clip.duration;
      const last = Math.max(...exp.samples.map((s) => s.time));
      if (!(clip.duration + TIME_TOL_S >= last)) {
        fail(`clip "${clip.name}" lasts ${clip.duration} s, less than the last sample ${last} s`);
      }
    }

    const objects = exp.cells.map((c) => scene.getObjectByName(c.name) ?? null);
    let missingCount = 0;
    exp.cells.forEach((c, i) => {
      if (objects[i] === null) {
        missingCount++;
        if (report.missing_names.length < MAX_MISSING) report.missing_names.push(c.name);
      }
    });
    if (missingCount > 0) fail(`${missingCount} expected names not found in the scene`);

    const mixer = new THREE.AnimationMixer(scene);
    const action = clip ? mixer.clipAction(clip) : null;
    if (action && args.loop === 'once') {
      action.setLoop(THREE.LoopOnce, 1);
      action.clampWhenFinished = true;
    }
    action?.play();

    const pos = new THREE.Vector3();
    const quat = new THREE.Quaternion();
    const scl = new THREE.Vector3();
    let worstPos = 0;
    let worstRot = 0;
    let poseFailures = 0;
    const poseFail = (line) => {
      poseFailures++;
      fail(line);
    };

    exp.samples.forEach((sample, si) => {
      // A LoopOnce action that reached its end pauses; reset so each sample plays from 0.
      if (action && args.loop === 'once') action.reset();
      mixer.setTime(sample.time);
      scene.updateMatrixWorld(true);
      const where = `frame ${sample.frame} (t=${sample.time})`;
      exp.cells.forEach((cell, ci) => {
        const obj = objects[ci];
        if (!obj) return;
        obj.matrixWorld.decompose(pos, quat, scl);
        // Matrix4.decompose returns scale (1,1,1) and the identity rotation for a singular
        // matrix (three 0.187), so a zero scale cannot be seen through it: measure the world
        // scale as the lengths of the matrix's basis columns instead.
        const me = obj.matrixWorld.elements;
        scl.set(
          Math.hypot(me[0], me[1], me[2]),
          Math.hypot(me[4], me[5], me[6]),
          Math.hypot(me[8], me[9], me[10]),
        );
        const maxScale = Math.max(scl.x, scl.y, scl.z);
        if (hidden.has(`${cell.name}\u0000${si}`)) {
          if (!(maxScale < HIDDEN_SCALE_TOL) && visibleInWorld(obj)) {
            poseFail(`${cell.name} ${where}: should be hidden, world scale ${scl.toArray()}`);
          }
          return;
        }
        const e = cell.poses[si];
        const dp = Math.hypot(pos.x - e[0], pos.y - e[1], pos.z - e[2]);
        worstPos = worst(worstPos, dp);
        const bad = [];
        if (!(dp <= POSITION_TOL_M)) bad.push(`position off by ${dp} m`);
        if (maxScale < HIDDEN_SCALE_TOL) {
          // Zero scale: the rotation is undefined (decompose gives the identity).
          bad.push('hidden (world scale 0) where a visible pose is expected');
        } else {
          const dr = rotationAngleDeg(quat, e.slice(3));
          const ds = Math.max(Math.abs(scl.x - 1), Math.abs(scl.y - 1), Math.abs(scl.z - 1));
          worstRot = worst(worstRot, dr);
          if (!(dr <= ROTATION_TOL_DEG)) bad.push(`rotation off by ${dr} deg`);
          if (!(ds <= SCALE_TOL)) bad.push(`world scale ${scl.toArray().join(',')}`);
        }
        if (!visibleInWorld(obj)) bad.push('invisible');
        if (bad.length) poseFail(`${cell.name} ${where}: ${bad.join('; ')}`);
      });
    });
    // Volumes: the mesh of each listed object at its sample, morph targets applied.
    let worstVolume = 0;
    let volumesChecked = 0;
    const bySample = new Map();
    for (const v of exp.volumes ?? []) {
      if (!bySample.has(v.sample)) bySample.set(v.sample, []);
      bySample.get(v.sample).push(v);
    }
    for (const [si, list] of bySample) {
      if (action && args.loop === 'once') action.reset();
      mixer.setTime(exp.samples[si].time);
      scene.updateMatrixWorld(true);
      for (const v of list) {
        let mesh = null;
        scene.getObjectByName(v.name)?.traverse((o) => {
          if (!mesh && o.isMesh) mesh = o;
        });
        if (!mesh) {
          fail(`${v.name}: no mesh for its volume`);
          continue;
        }
        const got = meshVolume(THREE, mesh);
        const rel = Math.abs(got - v.volume) / Math.abs(v.volume);
        worstVolume = worst(worstVolume, rel);
        volumesChecked++;
        if (!(rel <= VOLUME_TOL)) fail(`${v.name} sample ${si}: volume ${got}, expected ${v.volume}`);
      }
    }
    report.volumes_checked = volumesChecked;
    report.worst_volume_relative = Number.isNaN(worstVolume) ? 'NaN' : worstVolume;
    poseFailureCount = poseFailures;
    report.worst_position_m = Number.isNaN(worstPos) ? 'NaN' : worstPos;
    report.worst_rotation_deg = Number.isNaN(worstRot) ? 'NaN' : worstRot;
    mixer.stopAllAction();
  }

  report.failures = failures;
  report.failure_count = failureCount;
  report.pose_failures = poseFailureCount;
  process.stdout.write(JSON.stringify(report) + '\n');
  process.exit(failureCount ? 1 : 0);
}

main().catch((e) => {
  process.stderr.write(`three_check: ${e?.stack ?? e}\n`);
  process.exit(2);
});
