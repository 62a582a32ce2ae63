"""Pure geometry: superquadric formulas, rotations and the camera."""
