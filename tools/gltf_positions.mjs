// World position of every node of a glTF or GLB file, as three.js plays its first animation.
//
//   node tools/gltf_positions.mjs FILE T1,T2,...
//
// prints {"names": [...], "positions": [[[x, y, z] for each node] for each time], "bones": [...],
// "skinned": [...]}, the nodes in the file's order (names as in the file, not as three.js
// sanitizes them); "bones" says which nodes three.js made Bones, "skinned" has for each
// SkinnedMesh its node, its skeleton's bones (node indices) and its vertices in the world as
// three.js skins them on the CPU ([[[x, y, z] for each vertex] for each time]). tests/test_gltf.py
// runs it to check the export in a real loader. three.js comes from tools/js: install it with
// `npm ci --prefix tools/js`. A GLB needs no polyfill in Node: without textures GLTFLoader
// touches no DOM, and TextDecoder is a global. A .gltf's data URI goes through three's
// FileLoader (fetch, which Node has), whose progress events need the one class Node lacks.
import { readFileSync } from 'node:fs';

globalThis.ProgressEvent ??= class ProgressEvent extends Event {
  constructor(type, init = {}) {
    super(type);
    Object.assign(this, init);
  }
};

const three = new URL('./js/node_modules/three/', import.meta.url);
const { AnimationMixer, LoopOnce, Vector3 } = await import(new URL('build/three.module.js', three));
const { GLTFLoader } = await import(new URL('examples/jsm/loaders/GLTFLoader.js', three));

const [file, times] = process.argv.slice(2);
const bytes = readFileSync(file);
const data = bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength);
const gltf = await new GLTFLoader().parseAsync(data, '');
const defs = gltf.parser.json.nodes;
const nodes = await Promise.all(defs.map((_, i) => gltf.parser.getDependency('node', i)));
const mixer = new AnimationMixer(gltf.scene);
const action = gltf.animations.length ? mixer.clipAction(gltf.animations[0]) : null;
action?.setLoop(LoopOnce, 1); // hold the last frame at the end instead of wrapping to the first
if (action) action.clampWhenFinished = true;
const meshes = [];
gltf.scene.traverse((object) => object.isSkinnedMesh && meshes.push(object));
const skinned = meshes.map((mesh) => ({
  node: nodes.findIndex((node) => node === mesh || node.children.includes(mesh)),
  bones: mesh.skeleton.bones.map((bone) => nodes.indexOf(bone)),
  vertices: [],
}));
const positions = times.split(',').map(Number).map((t) => {
  if (action) {
    action.reset().play();
    mixer.setTime(t);
  }
  gltf.scene.updateMatrixWorld(true);
  meshes.forEach((mesh, k) => {
    mesh.skeleton.update();
    const count = mesh.geometry.attributes.position.count;
    skinned[k].vertices.push(Array.from({ length: count }, (_, i) =>
      mesh.localToWorld(mesh.getVertexPosition(i, new Vector3())).toArray()));
  });
  return nodes.map((node) => node.getWorldPosition(new Vector3()).toArray());
});
const bones = nodes.map((node) => node.isBone === true);
console.log(JSON.stringify({ names: defs.map((def) => def.name), positions, bones, skinned }));
