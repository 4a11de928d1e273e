# A flat 100 m x 100 m grass field at the thesis' base station: the kinematic-like baseline.
name: open_field
size: [100, 100]
terrain:
  type: flat
  surface: grass
