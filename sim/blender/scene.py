"""The Blender scene of a firesim run, built with ``bpy`` (Blender 4.5): the gas as one Volume
object reading the run's VDB sequence, the solids as one mesh object per PLY file, a fire and a
wood-to-char material, a side camera, light, Cycles.

Imported only where ``bpy`` is: by ``firesim blender`` (bpy from PyPI) and by
``scripts/blender_setup.py`` inside the Blender application. It needs nothing else of firesim but
``sim.blender.plan`` (plain Python and numpy). Lengths are metres: one Blender unit is one metre.

The objects (names start with ``firesim_``):

- ``firesim_gas``: Volume data with ``filepath`` the first listed VDB file, ``is_sequence`` on,
  ``frame_start`` 1 and ``sequence_mode`` CLIP, so Blender loads file number ``frame +
  frame_offset``. ``frame_offset`` is keyframed (constant interpolation) per scene frame to make
  each frame load the last file written at or before it, whatever ``output.every`` is; with files
  on every frame it stays 0. Keyframes are data, so a saved .blend plays right without scripts.
  The velocity grid ``velocity`` is in m/s: ``velocity_unit`` SECOND, ``velocity_scale`` 1.
- ``firesim_SOLID_0001`` ...: each solid's PLY of a frame, shown (``hide_render`` and
  ``hide_viewport`` keyframed) from its frame until the next file's frame; the PLY's
  ``temperature`` [K] and ``char`` [0..1] vertex properties are mesh attributes.
- ``firesim_root``: an empty, the parent of all of them and of the camera and light, that turns
  the run's up (-gravity) onto Blender's +Z.
"""
from __future__ import annotations

import math
import os

import bpy
from mathutils import Matrix, Vector

from . import plan

GRID_DENSITY, GRID_TEMPERATURE, GRID_FLAME, GRID_VELOCITY = "density", "temperature", "flame", "velocity"
MESH_CHAR, MESH_TEMPERATURE = "char", "temperature"
WOOD = (0.62, 0.42, 0.22, 1.0)
"""Base colour of virgin wood (linear RGB, a light tan)."""
CHAR = (0.012, 0.010, 0.009, 1.0)
"""Base colour of char."""
SMOKE_COLOR = (0.45, 0.45, 0.45, 1.0)
"""Scattering colour of the smoke (grey)."""
EMBER_START = 700.0
"""K: the solid's blackbody emission starts here (just below the Draper point, 798 K, where hot
bodies begin to glow dull red) ..."""
EMBER_FULL = 1300.0
"""K: ... and reaches EMBER_STRENGTH here, rising with the square of the excess (and beyond)."""
EMBER_STRENGTH = 3.0
"""Surface emission strength of wood or char at EMBER_FULL."""
SUN_STRENGTH = 3.0  # W/m^2
WORLD_COLOR = (0.03, 0.032, 0.036, 1.0)
"""The world's colour, a dark grey that the flame stands out from and fills the shadows a little."""
DEFAULT_SIZE = (960, 540)
DEFAULT_SAMPLES = 64
VIEW_TRANSFORM = "Filmic"


def up_matrix(up):
    """Rotation (4x4) that turns the run's up onto Blender's +Z."""
    return Vector(up).rotation_difference(Vector((0.0, 0.0, 1.0))).to_matrix().to_4x4()


def _attribute(nodes, name, location):
    node = nodes.new("ShaderNodeAttribute")
    node.attribute_type = "GEOMETRY"
    node.attribute_name = name
    node.location = location
    return node


def _math(nodes, op, location, value=None):
    node = nodes.new("ShaderNodeMath")
    node.operation = op
    node.location = location
    if value is not None:
        node.inputs[1].default_value = value
    return node


def fire_material(strength: dict):
    """Principled Volume: extinction ``D * density`` per metre, grey scattering; emission
    ``S * flame * (T / T_ref)^4`` per metre with the colour Blackbody(T). ``strength`` is
    ``plan.strengths``'s dict."""
    mat = bpy.data.materials.new("firesim_fire")
    mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    nodes.clear()
    out = nodes.new("ShaderNodeOutputMaterial")
    out.location = (300, 0)
    vol = nodes.new("ShaderNodeVolumePrincipled")
    vol.location = (0, 0)
    vol.inputs["Density Attribute"].default_value = GRID_DENSITY
    vol.inputs["Density"].default_value = strength["smoke"]
    vol.inputs["Color"].default_value = SMOKE_COLOR
    vol.inputs["Blackbody Intensity"].default_value = 0.0  # the emission below replaces the built-in one
    temp = _attribute(nodes, GRID_TEMPERATURE, (-900, -250))
    flame = _attribute(nodes, GRID_FLAME, (-900, -450))
    body = nodes.new("ShaderNodeBlackbody")
    body.location = (-300, -150)
    links.new(temp.outputs["Fac"], body.inputs["Temperature"])
    ratio = _math(nodes, "DIVIDE", (-650, -300), strength["t_ref"])
    links.new(temp.outputs["Fac"], ratio.inputs[0])
    fourth = _math(nodes, "POWER", (-450, -300), 4.0)
    links.new(ratio.outputs[0], fourth.inputs[0])
    clamp = nodes.new("ShaderNodeClamp")  # flame is 0..1; clamp guards interpolation overshoot
    clamp.location = (-650, -500)
    links.new(flame.outputs["Fac"], clamp.inputs["Value"])
    times = _math(nodes, "MULTIPLY", (-250, -400))
    links.new(fourth.outputs[0], times.inputs[0])
    links.new(clamp.outputs[0], times.inputs[1])
    scale = _math(nodes, "MULTIPLY", (-80, -400), strength["emission"])
    scale.label = "S [1/m]"
    links.new(times.outputs[0], scale.inputs[0])
    links.new(body.outputs["Color"], vol.inputs["Emission Color"])
    links.new(scale.outputs[0], vol.inputs["Emission Strength"])
    links.new(vol.outputs["Volume"], out.inputs["Volume"])
    return mat


def solid_material():
    """Principled BSDF: base colour from WOOD to CHAR by the ``char`` attribute, emission
    Blackbody(T) of the ``temperature`` attribute [K] with strength EMBER_STRENGTH * x^2,
    x = max(0, (T - EMBER_START) / (EMBER_FULL - EMBER_START))."""
    mat = bpy.data.materials.new("firesim_solid")
    mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    nodes.clear()
    out = nodes.new("ShaderNodeOutputMaterial")
    out.location = (300, 0)
    bsdf = nodes.new("ShaderNodeBsdfPrincipled")
    bsdf.location = (0, 0)
    bsdf.inputs["Roughness"].default_value = 0.75
    char = _attribute(nodes, MESH_CHAR, (-700, 200))
    mix = nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    mix.clamp_factor = True
    mix.location = (-400, 200)
    links.new(char.outputs["Fac"], mix.inputs["Factor"])
    socket_a = next(s for s in mix.inputs if s.identifier == "A_Color")
    socket_b = next(s for s in mix.inputs if s.identifier == "B_Color")
    socket_a.default_value, socket_b.default_value = WOOD, CHAR
    links.new(next(s for s in mix.outputs if s.identifier == "Result_Color"), bsdf.inputs["Base Color"])
    temp = _attribute(nodes, MESH_TEMPERATURE, (-700, -250))
    body = nodes.new("ShaderNodeBlackbody")
    body.location = (-400, -200)
    links.new(temp.outputs["Fac"], body.inputs["Temperature"])
    links.new(body.outputs["Color"], bsdf.inputs["Emission Color"])
    ramp = nodes.new("ShaderNodeMapRange")
    ramp.location = (-400, -400)
    ramp.clamp = False
    ramp.inputs["From Min"].default_value = EMBER_START
    ramp.inputs["From Max"].default_value = EMBER_FULL
    ramp.inputs["To Min"].default_value = 0.0
    ramp.inputs["To Max"].default_value = 1.0
    links.new(temp.outputs["Fac"], ramp.inputs["Value"])
    floor = _math(nodes, "MAXIMUM", (-250, -400), 0.0)
    links.new(ramp.outputs["Result"], floor.inputs[0])
    square = _math(nodes, "POWER", (-150, -400), 2.0)
    links.new(floor.outputs[0], square.inputs[0])
    strength = _math(nodes, "MULTIPLY", (-50, -400), EMBER_STRENGTH)
    links.new(square.outputs[0], strength.inputs[0])
    links.new(strength.outputs[0], bsdf.inputs["Emission Strength"])
    links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    return mat


def _keyframe_visible(obj, first: int, last: int):
    """Show ``obj`` on frames first..last only (booleans: constant between keys)."""
    for attr in ("hide_render", "hide_viewport"):
        for frame, hidden in ((first - 1, True), (first, False), (last + 1, True)):
            setattr(obj, attr, hidden)
            obj.keyframe_insert(data_path=attr, frame=frame)


def _fcurves(id_data):
    """The F-curves animating ``id_data``: the action's own (Blender 4.x), else those of its slot
    in the action's layers (slotted actions, Blender 4.4 and later)."""
    ad = id_data.animation_data
    action = ad.action if ad else None
    if action is None:
        return []
    try:
        return list(action.fcurves)
    except AttributeError:
        pass
    out = []
    for layer in action.layers:
        for strip in layer.strips:
            bag = strip.channelbag(ad.action_slot)
            if bag is not None:
                out.extend(bag.fcurves)
    return out


def add_gas(vdb_files, first: int, last: int, root, material):
    """The Volume object reading the VDB sequence (module docstring)."""
    indices = [i for i, _ in vdb_files]
    vol = bpy.data.volumes.new("firesim_gas")
    vol.filepath = vdb_files[0][1]
    vol.grids.load()  # the grid names (Blender accepts a velocity grid only by a name it has read)
    if GRID_VELOCITY in vol.grids:
        vol.velocity_grid = GRID_VELOCITY
    vol.is_sequence = True
    vol.frame_start = 1
    vol.frame_duration = max(indices)
    vol.sequence_mode = "CLIP"
    vol.velocity_unit = "SECOND"  # the grid is in m/s: Blender moves it 1/fps of it per frame
    vol.velocity_scale = 1.0
    vol.materials.append(material)
    offsets = plan.sequence_offsets(indices, first, last)
    if any(offsets.values()):
        previous = None
        for f, off in offsets.items():
            if off != previous:
                vol.frame_offset = off
                vol.keyframe_insert(data_path="frame_offset", frame=f)
                previous = off
        for fc in _fcurves(vol):  # a step per key, also between frames (motion blur samples sub-frames)
            for k in fc.keyframe_points:
                k.interpolation = "CONSTANT"
    obj = bpy.data.objects.new("firesim_gas", vol)
    bpy.context.scene.collection.objects.link(obj)
    obj.parent = root
    return obj


def add_meshes(meshes: dict, last: int, root, material):
    """One object per solid and PLY file, visible from its frame to the next file's."""
    objects = {}
    for solid, items in meshes.items():
        for k, (index, path) in enumerate(items):
            before = set(bpy.data.objects)
            try:
                bpy.ops.wm.ply_import(filepath=path, import_attributes=True, merge_verts=False)
            except RuntimeError as e:
                raise plan.RunDirError(f"{path}: Blender cannot import it: {' '.join(str(e).split())[:200]}") from None
            for obj in set(bpy.data.objects) - before:
                obj.name = obj.data.name = f"firesim_{solid}_{index:04d}"
                obj.parent = root
                obj.data.materials.clear()
                obj.data.materials.append(material)
                obj.data.shade_smooth()
                until = items[k + 1][0] - 1 if k + 1 < len(items) else last
                _keyframe_visible(obj, index, until)
                objects.setdefault(solid, []).append((index, obj))
    return objects


def add_camera(cam: dict, root):
    data = bpy.data.cameras.new("firesim_camera")
    data.lens = cam["lens"]
    data.sensor_width = cam["sensor"]
    data.sensor_fit = "AUTO"
    data.clip_start, data.clip_end = cam["clip"]
    obj = bpy.data.objects.new("firesim_camera", data)
    bpy.context.scene.collection.objects.link(obj)
    # Blender's camera looks along its local -Z with +Y up
    rot = Matrix((cam["right"], cam["up"], [-c for c in cam["forward"]])).transposed()
    obj.matrix_basis = Matrix.Translation(Vector(cam["location"])) @ rot.to_4x4()
    obj.parent = root
    bpy.context.scene.camera = obj
    return obj


def add_light(cam: dict, root):
    """A sun from above and behind the camera's right shoulder, and a dark grey world."""
    data = bpy.data.lights.new("firesim_sun", type="SUN")
    data.energy = SUN_STRENGTH
    data.angle = math.radians(10.0)
    obj = bpy.data.objects.new("firesim_sun", data)
    bpy.context.scene.collection.objects.link(obj)
    toward = Vector([-c for c in cam["forward"]])  # toward the camera
    light_dir = -(Vector(cam["up"]) * 1.0 + toward * 0.8 + Vector(cam["right"]) * 0.5).normalized()
    obj.matrix_basis = light_dir.to_track_quat("-Z", "Y").to_matrix().to_4x4()
    obj.parent = root
    world = bpy.data.worlds.new("firesim_world")
    world.use_nodes = True
    bg = world.node_tree.nodes.get("Background") or world.node_tree.nodes.new("ShaderNodeBackground")
    bg.inputs["Color"].default_value = WORLD_COLOR
    bg.inputs["Strength"].default_value = 1.0
    bpy.context.scene.world = world
    return obj


def viewport(cam: dict):
    """The 3D views of the open file (the Blender application's; bpy's module has them too): clip
    distances for a centimetre scene (Blender's default near clip, 1 cm, would cut the solids)."""
    for screen in bpy.data.screens:
        for area in screen.areas:
            if area.type != "VIEW_3D":
                continue
            for space in area.spaces:
                if space.type == "VIEW_3D":
                    space.clip_start, space.clip_end = cam["clip"]


def reset():
    """An empty file: the start-up file without its objects (the preferences stay as they are)."""
    bpy.ops.wm.read_homefile(use_empty=True)


def build(run_dir: str, size=DEFAULT_SIZE, samples: int = DEFAULT_SAMPLES, flame_scale: float = 1.0,
          smoke_scale: float = 1.0, meshes: bool = True, log=print) -> dict:
    """Build the scene of the run in ``run_dir`` in the current Blender file, replacing what is
    there. Returns a dict: ``scene``, ``first``/``last`` frame, ``gas`` (the object or None),
    ``solids`` (solid -> [(frame, object)]), ``camera``, ``strengths``, ``name``."""
    manifest = plan.load_manifest(run_dir)
    name = plan.run_name(manifest, run_dir)
    vdb_files, mesh_files = plan.frame_files(run_dir, manifest)
    listed = sorted({i for i, _ in vdb_files} | {i for items in mesh_files.values() for i, _ in items})
    if not listed:
        raise plan.RunDirError(f"{run_dir}: run.json lists no frame with files yet")
    first, last = listed[0], listed[-1]
    box = plan.solids_box(mesh_files) if meshes else None
    box = box or plan.domain_box(manifest)
    cam = plan.camera(manifest, box, size[0] / size[1])
    strength = plan.strengths(manifest, vdb_files, cam["axis"], flame_scale, smoke_scale)

    reset()
    scene = bpy.context.scene
    scene.name = name
    scene.unit_settings.system = "METRIC"
    scene.unit_settings.scale_length = 1.0
    scene.unit_settings.length_unit = "CENTIMETERS"
    fps = float(((manifest.get("scene") or {}).get("time") or {}).get("fps", 24.0))
    scene.render.fps = max(1, round(fps))
    scene.render.fps_base = scene.render.fps / fps
    scene.frame_start, scene.frame_end = first, last
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = int(samples)
    scene.cycles.preview_samples = min(int(samples), 16)
    scene.cycles.use_denoising = True
    scene.cycles.volume_step_rate = 1.0
    scene.render.resolution_x, scene.render.resolution_y = int(size[0]), int(size[1])
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_mode = "RGB"
    scene.display_settings.display_device = "sRGB"
    scene.view_settings.view_transform = VIEW_TRANSFORM
    scene.view_settings.look = "None"
    scene.view_settings.exposure, scene.view_settings.gamma = 0.0, 1.0

    root = bpy.data.objects.new("firesim_root", None)
    scene.collection.objects.link(root)
    root.matrix_world = up_matrix(plan.up_vector(manifest))
    gas = add_gas(vdb_files, first, last, root, fire_material(strength)) if vdb_files else None
    solids = add_meshes(mesh_files, last, root, solid_material()) if meshes else {}
    camera = add_camera(cam, root)
    add_light(cam, root)
    viewport(cam)
    if gas is not None:  # the viewport's smoke as thick as the render's
        gas.data.display.density = max(strength["smoke"], 1e-5)
    scene.frame_set(first)
    log(f"blender: {name}: frames {first}..{last} ({len(vdb_files)} VDB files, "
        f"{sum(len(v) for v in mesh_files.values())} meshes); flame emission S = {strength['emission']:.3g} /m "
        f"(T_ref {strength['t_ref']:.0f} K), smoke D = {strength['smoke']:.3g} m^2/kg, from {strength['source']}")
    return {"scene": scene, "first": first, "last": last, "gas": gas, "solids": solids, "camera": camera,
            "strengths": strength, "name": name, "manifest": manifest}


def render(frames, out_dir: str, name: str, log=print, gas=None):
    """Render ``frames`` to ``out_dir/NAME_0001.png`` ...; returns (the paths, warnings: frames
    whose VDB file Blender could not load, rendered without gas)."""
    scene = bpy.context.scene
    os.makedirs(out_dir, exist_ok=True)
    paths, warnings = [], []
    for f in frames:
        scene.frame_set(f)
        if gas is not None:
            grids = gas.evaluated_get(bpy.context.evaluated_depsgraph_get()).data.grids
            if not grids.is_loaded or len(grids) == 0:
                why = grids.error_message or "no grids"
                warnings.append(f"frame {f}: rendered without gas: Blender cannot load {gas.data.name}'s file "
                                f"number {grids.frame}: {why}")
        path = os.path.join(out_dir, f"{name}_{f:04d}.png")
        scene.render.filepath = path
        bpy.ops.render.render(write_still=True)
        paths.append(path)
        log(f"blender: frame {f} -> {path}")
    return paths, warnings


def save(path: str):
    """Save the .blend (no .blend1 backup beside it)."""
    bpy.context.preferences.filepaths.save_version = 0
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(path), check_existing=False)
