"""Flip items and fixture: specs, SDF models that parse with valid inertia, resting stability on
the table, placement against the wall and the rotation measure."""

from __future__ import annotations

import dataclasses
import math
import os

import numpy as np
import pytest
from pydrake.common.value import AbstractValue
from pydrake.geometry import Box, Convex, Cylinder
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    ExternallyAppliedSpatialForce,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import CalcSpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantValueSource

from acp_drake.station.models import make_parser
from acp_drake.tasks.flip_objects import (
    FIXTURE,
    FIXTURE_LINK,
    FOOT_RADIUS,
    ITEM_KINDS,
    ITEM_LINK,
    LIGHT_FIXTURE,
    SUCCESS_ROTATION_DEG,
    TRAIN_ITEMS,
    UNSEEN_ITEMS,
    FixtureSpec,
    ItemSpec,
    far_top_edge,
    fixture_sdf_text,
    item_rotation_deg,
    item_sdf_text,
    pivot_weight_torque,
    place_item_against_fixture,
    prism_obj_text,
    rotate_about_pivot,
    write_fixture_model,
    write_item_model,
)

ALL_ITEMS = TRAIN_ITEMS + UNSEEN_ITEMS
PLANT_CONFIG = MultibodyPlantConfig(time_step=0.001, contact_model="hydroelastic_with_fallback",
                                    discrete_contact_approximation="lagged")


def _angle_deg(R_a: RotationMatrix, R_b: RotationMatrix) -> float:
    return math.degrees((R_a.inverse() @ R_b).ToAngleAxis().angle())


def _build(item: ItemSpec, fixture: FixtureSpec, folder, forces=None):
    """Table welded with its top at z = 0, the item and the fixture free; an optional constant
    list of ExternallyAppliedSpatialForce (body index filled in here, on the item)."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(PLANT_CONFIG, builder)
    parser = make_parser(plant)
    parser.AddModels(url="package://acp_drake/scene/table.sdf")
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("table_top"),
                     RigidTransform([0.5, 0.0, 0.0]))
    (item_model,) = parser.AddModels(str(write_item_model(item, folder)))
    (fixture_model,) = parser.AddModels(str(write_fixture_model(fixture, folder)))
    plant.Finalize()
    item_body = plant.GetBodyByName(ITEM_LINK, item_model)
    fixture_body = plant.GetBodyByName(FIXTURE_LINK, fixture_model)
    if forces:
        for force in forces:
            force.body_index = item_body.index()
        source = builder.AddSystem(ConstantValueSource(AbstractValue.Make(forces)))
        builder.Connect(source.get_output_port(), plant.get_applied_spatial_force_input_port())
    simulator = Simulator(builder.Build())
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    return simulator, plant, context, item_body, fixture_body


# --- The item sets ---------------------------------------------------------------------------

def test_item_sets_are_large_varied_and_disjoint():
    assert len(TRAIN_ITEMS) >= 15 and len(UNSEEN_ITEMS) >= 5
    names = [item.name for item in ALL_ITEMS]
    assert len(set(names)) == len(names)
    train_shapes = {(item.kind, item.dimensions) for item in TRAIN_ITEMS}
    assert not train_shapes & {(item.kind, item.dimensions) for item in UNSEEN_ITEMS}
    assert {item.kind for item in TRAIN_ITEMS} == set(ITEM_KINDS)
    assert {item.kind for item in UNSEEN_ITEMS} == set(ITEM_KINDS)


@pytest.mark.parametrize("item", ALL_ITEMS, ids=lambda item: item.name)
def test_items_are_in_range_and_fit_the_fixture(item):
    length, width, thickness = item.size
    assert 0.05 <= length <= 0.12 and 0.015 <= thickness <= 0.04
    assert 0.03 <= item.mass <= 0.25 and 0.3 <= item.mu <= 0.9
    for fixture in (FIXTURE, LIGHT_FIXTURE):
        assert thickness + 2 * FOOT_RADIUS < fixture.wall_height and width < fixture.base_size[1]
    # Light enough for the finger: lifting the far top edge takes well under 2 N.
    assert pivot_weight_torque(item) / -far_top_edge(item)[0] < 2.0
    if item.kind == "prism":  # its long face would lie flat on the wall short of a success
        length, _, height = item.dimensions
        assert math.degrees(math.atan2(length, height)) > SUCCESS_ROTATION_DEG + 2.0


def test_specs_reject_bad_values():
    with pytest.raises(ValueError, match="kind"):
        ItemSpec("x", "sphere", (0.01,), 0.1, 0.5)
    with pytest.raises(ValueError, match="dimensions"):
        ItemSpec("x", "cylinder", (0.01, 0.1, 0.02), 0.1, 0.5)
    with pytest.raises(ValueError, match="mass"):
        ItemSpec("x", "box", (0.1, 0.05, 0.02), 0.0, 0.5)
    with pytest.raises(ValueError, match="wall"):
        FixtureSpec(wall_height=0.01)
    with pytest.raises(ValueError, match="thicker"):
        low = dataclasses.replace(FIXTURE, base_size=(0.1, 0.24, 0.01), wall_height=0.019)
        place_item_against_fixture(TRAIN_ITEMS[0], low)
    with pytest.raises(ValueError, match="gap"):
        place_item_against_fixture(TRAIN_ITEMS[0], FIXTURE, gap=-0.01)
    with pytest.raises(ValueError, match="pass over"):  # jams against the wall at 72 degrees
        place_item_against_fixture(ItemSpec("short", "prism", (0.06, 0.03, 0.02), 0.03, 0.6),
                                   FIXTURE)
    assert LIGHT_FIXTURE.mass == pytest.approx(0.5) and FIXTURE.mass == pytest.approx(3.0)


# --- The models ------------------------------------------------------------------------------

def _shape_inertia_about_com(item: ItemSpec, folder):
    """Drake's own inertia of the item's shape (uniform density), about its centre of mass."""
    length, width, height = item.size
    if item.kind == "prism":
        path = folder / f"{item.name}.obj"
        volume = length * width * height / 2.0
        M = CalcSpatialInertia(Convex(str(path)), item.mass / volume)
    elif item.kind == "box":
        M = CalcSpatialInertia(Box(length, width, height), item.mass / (length * width * height))
    else:
        r, length = item.dimensions
        M = CalcSpatialInertia(Cylinder(r, length), item.mass / (math.pi * r * r * length))
        M = M.ReExpress(RotationMatrix.MakeYRotation(math.pi / 2))  # axis z -> x
    return M.get_mass(), M.Shift(M.get_com()).CalcRotationalInertia().CopyToFullMatrix3()


def test_models_parse_as_free_bodies_with_their_mass_and_inertia(tmp_path):
    plant = AddMultibodyPlant(PLANT_CONFIG, DiagramBuilder())[0]
    parser = make_parser(plant)
    models = {item.name: parser.AddModels(str(write_item_model(item, tmp_path)))[0]
              for item in ALL_ITEMS}
    fixtures = [parser.AddModels(str(write_fixture_model(f, tmp_path)))[0]
                for f in (FIXTURE, LIGHT_FIXTURE)]  # Drake throws on an invalid inertia
    plant.Finalize()
    assert plant.num_bodies() == 1 + len(ALL_ITEMS) + 2
    for item in ALL_ITEMS:
        body = plant.GetBodyByName(ITEM_LINK, models[item.name])
        assert body.is_floating_base_body()
        M = body.default_spatial_inertia()
        mass, I_com = _shape_inertia_about_com(item, tmp_path)
        assert M.get_mass() == pytest.approx(item.mass) and mass == pytest.approx(item.mass)
        I_body = M.Shift(M.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
        np.testing.assert_allclose(I_body, I_com, rtol=1e-6, atol=1e-12, err_msg=item.name)
        # The shape lies in x <= 0, z >= 0 and its bottom is one foot radius above the origin.
        assert M.get_com()[0] < -FOOT_RADIUS and M.get_com()[2] > FOOT_RADIUS
    for spec, model in zip((FIXTURE, LIGHT_FIXTURE), fixtures, strict=True):
        body = plant.GetBodyByName(FIXTURE_LINK, model)
        assert body.is_floating_base_body()
        assert body.default_spatial_inertia().get_mass() == pytest.approx(spec.mass)
        assert body.default_spatial_inertia().get_com()[0] > 0.0  # behind the wall's face


def test_sdf_text_is_self_contained_for_boxes_and_cylinders():
    plant = AddMultibodyPlant(PLANT_CONFIG, DiagramBuilder())[0]
    parser = make_parser(plant)
    for item in (TRAIN_ITEMS[0], UNSEEN_ITEMS[-1]):
        assert item.kind != "prism"
        parser.AddModelsFromString(item_sdf_text(item), "sdf")
    parser.AddModelsFromString(fixture_sdf_text(FIXTURE), "sdf")
    plant.Finalize()
    assert "<drake:rigid_hydroelastic/>" in item_sdf_text(UNSEEN_ITEMS[0])
    assert "<drake:declare_convex/>" in item_sdf_text(TRAIN_ITEMS[10])


def test_models_are_written_atomically(tmp_path):
    prism = next(item for item in TRAIN_ITEMS if item.kind == "prism")
    path = write_item_model(prism, tmp_path)
    assert path == tmp_path / f"{prism.name}.sdf" and path.read_text() == item_sdf_text(prism)
    assert (tmp_path / f"{prism.name}.obj").read_text() == prism_obj_text(prism)
    write_item_model(prism, tmp_path)  # replacing is fine
    fixture_path = write_fixture_model(LIGHT_FIXTURE, tmp_path / "new")
    assert fixture_path.read_text() == fixture_sdf_text(LIGHT_FIXTURE)
    leftovers = [name for name in os.listdir(tmp_path) if name.endswith(".tmp")]
    assert not leftovers
    with pytest.raises(ValueError, match="prism"):
        prism_obj_text(TRAIN_ITEMS[0])


# --- Placement and rotation ------------------------------------------------------------------

def test_placement_puts_the_item_against_the_wall_on_the_table():
    item = TRAIN_ITEMS[3]
    X_WF, X_WI = place_item_against_fixture(item, FIXTURE, (0.6, 0.1, math.pi / 2), gap=0.004)
    np.testing.assert_allclose(X_WF.translation(), [0.6, 0.1, 0.0], atol=1e-12)
    np.testing.assert_allclose(X_WI.translation(), [0.6, 0.096, 0.0], atol=1e-12)  # -x -> -y
    np.testing.assert_allclose(X_WI.rotation().matrix(), X_WF.rotation().matrix(), atol=1e-12)
    X_WF, X_WI = place_item_against_fixture(item, FIXTURE)
    np.testing.assert_allclose(X_WI.translation(), X_WF.translation(), atol=1e-12)  # touching
    assert (X_WI @ far_top_edge(item))[0] < X_WF.translation()[0] - 0.1  # robot side (-x)


def test_item_rotation_measures_the_pivot_angle():
    _, X_WI = place_item_against_fixture(TRAIN_ITEMS[0], FIXTURE, (0.55, -0.05, 0.7))
    R0 = X_WI.rotation()
    assert item_rotation_deg(R0, R0) == pytest.approx(0.0, abs=1e-6)
    for angle in (30.0, 90.0, 120.0):
        X_up = rotate_about_pivot(X_WI, angle)
        assert item_rotation_deg(R0, X_up.rotation()) == pytest.approx(angle)
        assert item_rotation_deg(R0.matrix(), X_up.rotation().matrix()) == pytest.approx(angle)
        np.testing.assert_allclose(X_up.translation(), X_WI.translation(), atol=1e-12)
    # The far end rises, the pivot edge stays on the table.
    p_far = rotate_about_pivot(X_WI, 90.0) @ far_top_edge(TRAIN_ITEMS[0])
    assert p_far[2] > 0.05
    assert item_rotation_deg(R0, (X_WI @ RigidTransform(RotationMatrix.MakeZRotation(1.0)))
                             .rotation()) == pytest.approx(0.0, abs=1e-6)  # yaw is no flip


# --- Simulation ------------------------------------------------------------------------------

@pytest.mark.parametrize("item", ALL_ITEMS, ids=lambda item: item.name)
def test_item_and_fixture_rest_stably(item, tmp_path):
    simulator, plant, context, item_body, fixture_body = _build(item, FIXTURE, tmp_path)
    X_WF, X_WI = place_item_against_fixture(item, FIXTURE, (0.6, 0.05, 0.3))
    plant.SetFreeBodyPose(context, item_body, X_WI)
    plant.SetFreeBodyPose(context, fixture_body, X_WF)
    simulator.AdvanceTo(1.0)
    for body, X0 in ((item_body, X_WI), (fixture_body, X_WF)):
        X = plant.EvalBodyPoseInWorld(context, body)
        assert np.linalg.norm(X.translation() - X0.translation()) < 0.002
        assert _angle_deg(X0.rotation(), X.rotation()) < 1.0
    R_now = plant.EvalBodyPoseInWorld(context, item_body).rotation()
    assert item_rotation_deg(X_WI.rotation(), R_now) < 0.5


def _force(p_BoBq_B, f_W) -> ExternallyAppliedSpatialForce:
    force = ExternallyAppliedSpatialForce()
    force.p_BoBq_B = np.asarray(p_BoBq_B, dtype=float)
    force.F_Bq_W = SpatialForce(np.zeros(3), np.asarray(f_W, dtype=float))
    return force


@pytest.mark.parametrize("item", [TRAIN_ITEMS[7], TRAIN_ITEMS[12], TRAIN_ITEMS[16]],
                         ids=lambda item: item.name)
def test_lifting_the_far_edge_flips_the_item_and_the_fixture_holds(item, tmp_path):
    # 2 N into the wall plus twice the lift the weight needs, at the far top edge.
    p = far_top_edge(item)
    lift = 2.0 * pivot_weight_torque(item) / -p[0]
    forces = [_force(p, [2.0, 0.0, lift])]
    simulator, plant, context, item_body, fixture_body = _build(item, FIXTURE, tmp_path, forces)
    X_WF, X_WI = place_item_against_fixture(item, FIXTURE)
    plant.SetFreeBodyPose(context, item_body, X_WI)
    plant.SetFreeBodyPose(context, fixture_body, X_WF)
    rotation = 0.0
    while rotation < SUCCESS_ROTATION_DEG and context.get_time() < 0.6:
        simulator.AdvanceTo(context.get_time() + 0.01)
        R_now = plant.EvalBodyPoseInWorld(context, item_body).rotation()
        rotation = item_rotation_deg(X_WI.rotation(), R_now)
    assert rotation >= SUCCESS_ROTATION_DEG
    X = plant.EvalBodyPoseInWorld(context, fixture_body)
    assert np.linalg.norm(X.translation() - X_WF.translation()) < 0.002


@pytest.mark.parametrize("fixture, slides", [(FIXTURE, False), (LIGHT_FIXTURE, True)],
                         ids=["heavy", "light"])
def test_a_push_into_the_wall_slides_only_the_light_fixture(fixture, slides, tmp_path):
    item = TRAIN_ITEMS[3]
    forces = [_force([-FOOT_RADIUS - item.size[0], 0.0, FOOT_RADIUS + item.size[2] / 2],
                     [4.0, 0.0, 0.0])]
    simulator, plant, context, item_body, fixture_body = _build(item, fixture, tmp_path, forces)
    X_WF, X_WI = place_item_against_fixture(item, fixture)
    plant.SetFreeBodyPose(context, item_body, X_WI)
    plant.SetFreeBodyPose(context, fixture_body, X_WF)
    simulator.AdvanceTo(0.5)
    X = plant.EvalBodyPoseInWorld(context, fixture_body)
    moved = X.translation()[0] - X_WF.translation()[0]
    assert (moved > 0.01) if slides else (abs(moved) < 0.001)
