"""Contact: rigid tools (SDF node-to-surface penalty, Coulomb friction) and particle–particle contact.

* :class:`RigidTool` — a rigid body given by a signed distance field on a body-frame grid, with a
  prescribed translation (constant or piecewise-linear table) and optional angular velocity;
  penalty k = max(SLSFAC·SFS·K·V^{1/3}, 0.5·SOFSCL·m/Δt²), VDC damping, friction
  μ = FD + (FS − FD)e^{−DC|v_t|}; its reaction force and moment are the measured tool force.
* :class:`ParticleContact` — penalty on the overlap of particle spheres (radius ½V^{1/3}) between
  parts and between particles whose bonds have broken (ISC), cell-list search.
* :mod:`spgfem.contact.sdf` — SDF grids: box, sphere, cylinder, plane, any closed triangle surface.
"""
from .friction import friction_coefficient, penalty_friction
from .rigid import (ContactGroup, Motion, RigidTool, group_from_model, group_from_spg, rotation_matrix,
                    surface_nodes)
from .sdf import (SDFGrid, box_sdf, cylinder_sdf, plane_sdf, sdf_from_mesh_file, sdf_from_triangles,
                  sphere_sdf)

__all__ = ["ContactGroup", "Motion", "RigidTool", "SDFGrid", "box_sdf", "cylinder_sdf",
           "friction_coefficient", "group_from_model", "group_from_spg", "penalty_friction", "plane_sdf", "rotation_matrix",
           "sdf_from_mesh_file", "sdf_from_triangles", "sphere_sdf", "surface_nodes"]
from .particle import ParticleContact, ParticleGroup, spg_bonded_keys
from .particle import group_from_spg as particle_group_from_spg

__all__ += ["ParticleContact", "ParticleGroup", "particle_group_from_spg", "spg_bonded_keys"]
