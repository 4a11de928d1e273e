# Open-loop figures on flat grass: straight, turn in place, circle of radius 1 m.
name: open_field
seed: 0
duration: 40
world: ../open_field.yaml
commands:
  - [0.0, 0.5, 0.0]
  - [10.0, 0.0, 0.5]
  - [20.0, 0.3, 0.3]
