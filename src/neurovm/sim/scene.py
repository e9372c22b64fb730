"""Placing the cubes of a scene (:meth:`neurovm.sim.world.World.reset`), as they are or as a
:class:`~neurovm.sim.perturb.Perturbation` draws them.

Unperturbed, a cube at level h of base k starts at :func:`~neurovm.sim.geometry.cube_position`
with the base's yaw, side CUBE_SIDE and mass CUBE_MASS, all cubes sharing one collision shape.
Perturbed, each cube has its own side and mass, is offset in x, y and yaw, and stands on the
cube below it: its centre is half its side above the top of the one below plus the hair of air
(CUBE_PITCH - CUBE_SIDE) the unperturbed towers have.
"""

from __future__ import annotations

from collections.abc import Sequence

from neurovm.blocks.vocabulary import checked_block_number as block_number
from neurovm.sim._pybullet import pb
from neurovm.sim.geometry import CUBE_PITCH, CUBE_SIDE, base_yaw, cube_position
from neurovm.sim.perturb import Perturbation

CUBE_MASS = 2.0  # kg
AIR = CUBE_PITCH - CUBE_SIDE  # m, between a placed cube and the one under it
#: Steps a reset runs before the episode (0.3 s, the arm at rest): at its first step every
#: cube falls for one step before its contact acts (g * dt = 0.041 m/s on a cube, 0.002 on
#: the ground), then its 0.1 mm of air; by step 48 the fastest moves 1e-4 m/s, by 72 5e-5,
#: where it stays. Eq. 11 charged that landing as motion, five times over (the stride):
#: 0.014 for a problem with nothing to move, a fifth of a typical episode's (prob29 F6).
SETTLE_STEPS = 72

# One colour per block, in block-number order; cycled beyond ten blocks.
BLOCK_COLOURS = (
    (0.90, 0.10, 0.10, 1.0),  # red
    (0.95, 0.85, 0.10, 1.0),  # yellow
    (0.15, 0.45, 0.95, 1.0),  # blue
    (0.10, 0.75, 0.25, 1.0),  # green
    (0.95, 0.50, 0.05, 1.0),  # orange
    (0.60, 0.20, 0.80, 1.0),  # purple
    (0.10, 0.10, 0.10, 1.0),  # black
    (0.10, 0.80, 0.80, 1.0),  # cyan
    (0.95, 0.45, 0.70, 1.0),  # pink
    (0.55, 0.35, 0.15, 1.0),  # brown
)


def place_cubes(client: int, towers: Sequence[Sequence[str]], num_bases: int, *, fast: bool,
                sleep_at_reset: bool,
                perturbation: Perturbation | None = None) -> list[tuple[int, str, int]]:
    """Create the cubes of ``towers`` (one list per base, bottom to top) in ``client``;
    ``(block number, name, body id)`` in creation order."""
    cubes = []
    shape = pb.createCollisionShape(
        pb.GEOM_BOX, halfExtents=[CUBE_SIDE / 2] * 3, physicsClientId=client
    )
    for k, tower in enumerate(towers):
        yaw = base_yaw(k, num_bases)
        top = 0.0  # perturbed: the top face of the tower so far (m)
        for h, name in enumerate(tower):
            colour = BLOCK_COLOURS[block_number(name) % len(BLOCK_COLOURS)]
            side, mass = CUBE_SIDE, CUBE_MASS
            position = cube_position(k, h, num_bases).tolist()
            orientation = pb.getQuaternionFromEuler((0.0, 0.0, yaw))
            body_shape = shape
            if perturbation is not None:
                d = perturbation.cube(block_number(name), CUBE_SIDE, CUBE_MASS)
                side, mass = d.side, d.mass
                position = [position[0] + d.dx, position[1] + d.dy,
                            top + (AIR if h else 0.0) + side / 2]
                top = position[2] + side / 2
                orientation = pb.getQuaternionFromEuler((0.0, 0.0, yaw + d.dyaw))
                if side != CUBE_SIDE:
                    body_shape = pb.createCollisionShape(
                        pb.GEOM_BOX, halfExtents=[side / 2] * 3, physicsClientId=client)
            visual = pb.createVisualShape(
                pb.GEOM_BOX, halfExtents=[side / 2] * 3, rgbaColor=colour, physicsClientId=client
            )
            body = pb.createMultiBody(
                baseMass=mass,
                baseCollisionShapeIndex=body_shape,
                baseVisualShapeIndex=visual,
                basePosition=position,
                baseOrientation=orientation,
                physicsClientId=client,
            )
            if perturbation is not None and perturbation.setting.friction_scale != 1.0:
                friction = pb.getDynamicsInfo(body, -1, physicsClientId=client)[1]
                pb.changeDynamics(body, -1, physicsClientId=client,
                                  lateralFriction=friction * perturbation.setting.friction_scale)
            if fast:
                pb.changeDynamics(
                    body, -1, activationState=pb.ACTIVATION_STATE_ENABLE_SLEEPING,
                    physicsClientId=client,
                )
                if sleep_at_reset:
                    pb.changeDynamics(
                        body, -1, activationState=pb.ACTIVATION_STATE_SLEEP, physicsClientId=client
                    )
            cubes.append((block_number(name), name, body))
    return cubes


def settle_cubes(client: int, steps: int) -> None:
    """Step ``client`` ``steps`` times (the cubes land; the World counts none of them)."""
    for _ in range(steps):
        pb.stepSimulation(physicsClientId=client)
