"""File output shared by posed models and fit results."""

from __future__ import annotations

from pathlib import Path

SCENE_FORMATS = (".glb", ".obj", ".ply")


def export_scene(scene, path) -> Path:
    """Write a trimesh Scene as GLB, OBJ or PLY, chosen by ``path``'s suffix.

    GLB keeps the node tree and part names; OBJ keeps part names as objects;
    PLY has no notion of parts, so the parts are merged into one mesh.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SCENE_FORMATS:
        raise ValueError(f"path must end in one of {SCENE_FORMATS}, got {path.name!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".ply":
        mesh = scene.to_geometry()
        mesh.export(path)
    else:
        scene.export(path)
    return path
