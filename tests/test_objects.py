"""Tests of the object catalogue, the ObjectModel -> MjSpec path and user-mesh loading."""
from __future__ import annotations

import itertools
import math

import mujoco
import numpy as np
import pytest
import trimesh

from lerobot_env_telecatch.objects import (
    TRAIN_OBJECTS,
    UNSEEN_OBJECTS,
    ObjectModel,
    Part,
    get_object,
    load_mesh_object,
    object_names,
    register_object,
)
from lerobot_env_telecatch.objects.catalog import BUILDERS
from lerobot_env_telecatch.objects.geometry import mesh_volume_and_centroid
from lerobot_env_telecatch.objects.hull import convex_hull

CATALOGUE = TRAIN_OBJECTS + UNSEEN_OBJECTS
DT = 1.0 / 300.0


def compile_object(obj: ObjectModel, floor: bool = False) -> tuple[mujoco.MjModel, int]:
    """A model with (optionally) a floor plane and one free body holding ``obj``'s geoms."""
    spec = mujoco.MjSpec()
    spec.option.timestep = DT
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    if floor:
        plane = spec.worldbody.add_geom()
        plane.type = mujoco.mjtGeom.mjGEOM_PLANE
        plane.size = [1.0, 1.0, 0.1]
    body = spec.worldbody.add_body(name="object", pos=[0.0, 0.0, 0.0])
    body.add_freejoint(name="object_free")
    names = obj.add_to(spec, body)
    assert names == [f"object/{i}" for i in range(len(obj.parts))]
    model = spec.compile()
    return model, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "object")


def drop_on_floor(obj: ObjectModel, seconds: float = 1.0) -> mujoco.MjData:
    """Release ``obj`` slightly tilted 5 cm above a plane and simulate ``seconds``."""
    model, _ = compile_object(obj, floor=True)
    data = mujoco.MjData(model)
    data.qpos[:3] = [0.0, 0.0, 0.05 + obj.size_m / 2.0]
    data.qpos[3:7] = [math.cos(0.1), math.sin(0.1), 0.0, 0.0]  # 0.2 rad about x
    for _ in range(round(seconds / DT)):
        mujoco.mj_step(model, data)
    return data


def geom_signature(model: mujoco.MjModel) -> tuple:
    return tuple(getattr(model, f).tobytes() for f in
                 ("geom_type", "geom_size", "geom_pos", "geom_quat", "geom_rgba", "body_mass"))


# ---------------------------------------------------------------- catalogue


def test_registry_lists_paper_categories():
    assert TRAIN_OBJECTS == ("ball", "bear", "cookie", "cup", "fish", "ipod", "showerhead",
                             "teapot", "truck", "vase")
    assert UNSEEN_OBJECTS == ("eraser", "telephone", "bottle")
    assert object_names("train") == list(TRAIN_OBJECTS)
    assert object_names("unseen") == list(UNSEEN_OBJECTS)
    assert set(CATALOGUE) <= set(object_names())


@pytest.mark.parametrize("name", CATALOGUE)
def test_catalogue_object_compiles_with_nominal_mass_size_and_com(name):
    obj = get_object(name)
    model, body = compile_object(obj)
    assert model.body_mass[body] == pytest.approx(obj.mass, rel=0.01)
    assert 0.05 <= obj.size_m <= 0.20
    assert np.linalg.norm(model.body_ipos[body]) < 0.02
    object_geoms = np.flatnonzero(model.geom_bodyid == body)
    assert len(object_geoms) == len(obj.parts)
    assert set(model.geom_group[object_geoms]) == {2}
    assert set(model.geom_contype[object_geoms]) == {1}
    assert set(model.geom_conaffinity[object_geoms]) == {1}
    assert obj.task and obj.label in obj.task
    assert obj.split == ("train" if name in TRAIN_OBJECTS else "unseen")


@pytest.mark.parametrize("name", CATALOGUE)
def test_catalogue_object_falls_and_comes_to_rest(name):
    obj = get_object(name)
    data = drop_on_floor(obj)
    assert np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()
    assert np.linalg.norm(data.qvel[:3]) < 0.05  # m/s
    assert np.linalg.norm(data.qvel[3:]) < 1.0  # rad/s
    assert 0.0 < data.qpos[2] < obj.size_m  # resting on the floor, not through it


def test_same_object_built_twice_is_identical():
    for name, build in BUILDERS.items():
        first, second = build(), build()
        assert first.parts == second.parts
        assert geom_signature(compile_object(first)[0]) == geom_signature(compile_object(second)[0])


def test_distinct_objects_differ():
    signatures = {name: geom_signature(compile_object(get_object(name))[0]) for name in CATALOGUE}
    for a, b in itertools.combinations(CATALOGUE, 2):
        assert signatures[a] != signatures[b], (a, b)
    main_colours = [get_object(name).parts[0].rgba for name in CATALOGUE]
    assert len(set(main_colours)) == len(CATALOGUE)


def test_container_and_compound_shapes_have_their_pieces():
    assert len(get_object("cup").parts) >= 14  # wall ring + base + handle
    assert len(get_object("truck").parts) >= 6  # cab + bed + 4 wheels
    assert len(get_object("teapot").parts) >= 4  # body, knob, spout, handle
    assert [p.kind for p in get_object("ball").parts] == ["sphere"]


def test_scaled_object_keeps_density_and_centre():
    obj = get_object("teapot")
    bigger = obj.scaled(1.2)
    assert bigger.size_m == pytest.approx(1.2 * obj.size_m)
    assert bigger.mass == pytest.approx(obj.mass * 1.2 ** 3)
    assert obj.scaled(0.5, mass=0.1).mass == 0.1


@pytest.mark.parametrize("name", ["teapot", "cup", "truck"])
def test_runtime_rescale_fields_match_a_recompiled_scaled_object(name):
    """Documents the in-place rescale recipe: scaling these model fields equals recompiling."""
    factor = 1.05
    obj = get_object(name)
    nominal, body = compile_object(obj)
    scaled, _ = compile_object(obj.scaled(factor))
    geoms = np.flatnonzero(nominal.geom_bodyid == body)
    bvh = slice(nominal.body_bvhadr[body], nominal.body_bvhadr[body] + nominal.body_bvhnum[body])
    for field, power, rows in [("geom_size", 1, geoms), ("geom_pos", 1, geoms),
                               ("geom_rbound", 1, geoms), ("geom_aabb", 1, geoms),
                               ("body_mass", 3, body), ("body_inertia", 5, body),
                               ("body_ipos", 1, body), ("bvh_aabb", 1, bvh)]:
        expected = getattr(nominal, field)[rows] * factor ** power
        np.testing.assert_allclose(getattr(scaled, field)[rows], expected, rtol=1e-6, atol=1e-9,
                                   err_msg=field)


def test_unknown_name_lists_accepted_names():
    with pytest.raises(ValueError, match="teapot"):
        get_object("spaceship")
    with pytest.raises(ValueError):
        object_names("validation")


def test_register_object_adds_and_refuses_duplicates():
    custom = ObjectModel(name="test_die", label="die", split="user",
                         parts=(Part("box", (0.01, 0.01, 0.01)),), mass=0.005)
    register_object(custom)
    assert get_object("test_die") is custom
    assert "test_die" in object_names("user")
    with pytest.raises(ValueError, match="already registered"):
        register_object(custom)
    register_object(custom, overwrite=True)


def test_object_model_recentres_off_centre_parts():
    obj = ObjectModel(name="offset", label="offset", split="user", mass=0.1,
                      parts=(Part("sphere", (0.02,), (0.3, 0.0, 0.0)),
                             Part("box", (0.02, 0.02, 0.02), (0.4, 0.1, 0.0))))
    model, body = compile_object(obj)
    assert np.linalg.norm(model.body_ipos[body]) < 1e-6
    assert model.body_mass[body] == pytest.approx(0.1, rel=1e-6)


def test_bad_part_is_rejected():
    with pytest.raises(ValueError):
        Part("torus", (0.1,))
    with pytest.raises(ValueError):
        Part("box", (0.1, 0.1))


# ---------------------------------------------------------------- user meshes


def l_prism(unit: float = 0.02) -> trimesh.Trimesh:
    """A closed L-shaped prism: arms 4 x 1 units, 1 unit thick (``unit`` in m)."""
    outline = np.array([(0, 0), (4, 0), (4, 1), (1, 1), (1, 4), (0, 4), (0, 1)], dtype=float)
    caps = [(0, 1, 2), (0, 2, 3), (0, 3, 6), (6, 3, 4), (6, 4, 5)]  # counter-clockwise from +z
    n = len(outline)
    vertices = np.vstack([np.c_[outline, np.zeros(n)], np.c_[outline, np.ones(n)]]) * unit
    faces = [(c, b, a) for a, b, c in caps] + [(a + n, b + n, c + n) for a, b, c in caps]
    for i in range(n):
        j = (i + 1) % n
        faces += [(i, j, j + n), (i, j + n, i + n)]
    mesh = trimesh.Trimesh(vertices, np.array(faces), process=False)
    assert mesh.is_watertight and mesh.volume > 0
    return mesh


def dumbbell() -> trimesh.Trimesh:
    """Two 4 cm cubes joined by a 1.2 cm bar: three closed components, 14 cm long."""
    left = trimesh.creation.box((0.04, 0.04, 0.04))
    left.apply_translation((-0.05, 0, 0))
    right = trimesh.creation.box((0.04, 0.04, 0.04))
    right.apply_translation((0.05, 0, 0))
    bar = trimesh.creation.cylinder(0.006, 0.07, sections=16)
    bar.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, (0, 1, 0)))
    return trimesh.util.concatenate([left, bar, right])


def assert_parts_convex(obj: ObjectModel):
    for part in obj.parts:
        assert part.kind == "mesh"
        v, f = part.vertices, part.faces
        normals = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
        heights = np.einsum("fk,vfk->vf", normals, v[:, None, :] - v[f[:, 0]][None])
        assert heights.max() <= 1e-12, "a vertex lies outside a face plane: not convex"
        assert part.volume > 0


def assert_compiles_and_falls(obj: ObjectModel):
    model, body = compile_object(obj)
    assert model.body_mass[body] == pytest.approx(obj.mass, rel=0.01)
    data = drop_on_floor(obj)
    assert np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()
    assert 0.0 < data.qpos[2] < obj.size_m


def test_dumbbell_obj_loads_as_one_hull_per_component(tmp_path):
    path = tmp_path / "dumbbell.obj"
    dumbbell().export(path)
    obj = load_mesh_object(path, mass=0.3)
    assert obj.split == "user" and obj.name == "dumbbell"
    assert len(obj.parts) == 3
    assert obj.size_m == pytest.approx(0.14, abs=1e-6)
    assert_parts_convex(obj)
    assert_compiles_and_falls(obj)


def test_l_shaped_stl_is_split_into_convex_pieces(tmp_path):
    mesh = l_prism()
    path = tmp_path / "ell.stl"
    mesh.export(path)
    obj = load_mesh_object(path, name="ell", mass=0.05)
    single_hull_volume = mesh_volume_and_centroid(*convex_hull(mesh.vertices))[0]
    assert 2 <= len(obj.parts) <= 4
    assert obj.volume < single_hull_volume
    assert obj.volume >= mesh.volume - 1e-12
    assert_parts_convex(obj)
    assert_compiles_and_falls(obj)


def test_scale_and_max_parts_are_applied(tmp_path):
    boxes = []
    for k in range(5):
        piece = trimesh.creation.box((0.01 + 0.005 * k,) * 3)
        piece.apply_translation((0.04 * k, 0, 0))
        boxes.append(piece)
    path = tmp_path / "boxes.obj"
    trimesh.util.concatenate(boxes).export(path)
    obj = load_mesh_object(path, scale=0.5, max_parts=3)
    assert len(obj.parts) == 3
    assert obj.size_m == pytest.approx(0.5 * (0.16 + 0.015 + 0.005), abs=1e-6)
    assert_parts_convex(obj)


def test_get_object_loads_a_mesh_path(tmp_path):
    path = tmp_path / "bell.obj"
    dumbbell().export(path)
    assert get_object(str(path)).split == "user"


@pytest.mark.parametrize("content", ["hello, this is not a mesh\n", "",
                                     "v 0 0 0\nv 1 0 0\nv 0 1 0\nv nan 0 1\n"
                                     "f 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n",
                                     "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\n"
                                     "f 1 2 3\nf 2 4 3\nf 1 3 2\nf 2 3 4\n"],
                         ids=["garbage", "empty", "nan-vertex", "flat"])
def test_malformed_mesh_file_raises_naming_the_file(tmp_path, content):
    path = tmp_path / "broken.obj"
    path.write_text(content)
    with pytest.raises(ValueError, match="broken.obj"):
        load_mesh_object(path)


def test_missing_or_wrong_type_file_raises_naming_the_file(tmp_path):
    with pytest.raises(ValueError, match="nowhere.stl"):
        load_mesh_object(tmp_path / "nowhere.stl")
    with pytest.raises(ValueError, match="nowhere.obj"):
        get_object(str(tmp_path / "nowhere.obj"))
    other = tmp_path / "mesh.ply"
    other.write_text("ply\n")
    with pytest.raises(ValueError, match="mesh.ply"):
        load_mesh_object(other)
