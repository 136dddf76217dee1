# ARIEL WidowX pick-and-place task registry.
#
# A task is a (target object, container, direction) triple. Each entry under `pairs` defines a
# forward task ("put the duck in the bowl", name `duck_in_bowl`) and its paired backward task
# ("take the duck out of the bowl", name `duck_out_of_bowl`). `split: train` pairs make up the
# prior data; `split: test` pairs are held out for generalization (new combinations, new objects,
# new containers). Meshes are paths inside `pybullet_data`; sizes are metres.
version: 1

objects:
  duck:        {phrase: duck,        mesh: duck_vhacd.obj,                 scale: 0.018,  mass: 0.05, rgba: [0.95, 0.80, 0.10, 1], split: train}
  teddy:       {phrase: teddy bear,  mesh: teddy2_VHACD_CHs.obj,           scale: 0.036,  mass: 0.05, rgba: [0.60, 0.38, 0.20, 1], split: train}
  lego:        {phrase: lego brick,  box: [0.036, 0.028, 0.028],                          mass: 0.05, rgba: [0.85, 0.10, 0.10, 1], split: train}
  cube:        {phrase: cube,        box: [0.032, 0.032, 0.032],                          mass: 0.05, rgba: [0.15, 0.35, 0.90, 1], split: train}
  block:       {phrase: jenga block, box: [0.065, 0.026, 0.024],                          mass: 0.04, rgba: [0.90, 0.75, 0.55, 1], split: train}
  pink_rock:   {phrase: pink rock,   mesh: random_urdfs/012/012.obj,       scale: 0.0048, mass: 0.05, rgba: [0.95, 0.45, 0.70, 1], split: train}
  green_gem:   {phrase: green gem,   mesh: random_urdfs/029/029.obj,       scale: 0.0048, mass: 0.05, rgba: [0.20, 0.75, 0.30, 1], split: train}
  orange_nut:  {phrase: orange nut,  mesh: random_urdfs/040/040.obj,       scale: 0.0048, mass: 0.05, rgba: [1.00, 0.55, 0.10, 1], split: train}
  mug:         {phrase: mug,         mesh: objects/mug.obj,                scale: 0.30,   mass: 0.06, rgba: [0.95, 0.95, 0.95, 1], split: test}
  cyan_stone:  {phrase: cyan stone,  mesh: random_urdfs/044/044.obj,       scale: 0.0048, mass: 0.05, rgba: [0.10, 0.85, 0.85, 1], split: test}
  purple_shell: {phrase: purple shell, mesh: random_urdfs/056/056.obj,     scale: 0.0048, mass: 0.05, rgba: [0.55, 0.25, 0.80, 1], split: test}

# shape: round (floor disc + ring wall) or rect (floor + four walls); a plate is a round container
# without walls. success_height: the target's centre must be below table + success_height to count
# as "in" (so an object still held above the container does not).
containers:
  bowl:   {phrase: bowl,   preposition: "in", shape: round, radius: 0.060, wall_height: 0.030, success_height: 0.050, rgba: [0.85, 0.85, 0.80, 1], split: train}
  box:    {phrase: box,    preposition: "in", shape: rect,  half_extents: [0.060, 0.060], wall_height: 0.040, success_height: 0.055, rgba: [0.55, 0.40, 0.25, 1], split: train}
  plate:  {phrase: plate,  preposition: "on", shape: round, radius: 0.065, wall_height: 0.0, success_height: 0.040, rgba: [0.95, 0.95, 0.95, 1], split: train}
  tray:   {phrase: tray,   preposition: "in", shape: rect,  half_extents: [0.080, 0.060], wall_height: 0.015, success_height: 0.040, rgba: [0.30, 0.30, 0.35, 1], split: train}
  pot:    {phrase: pot,    preposition: "in", shape: round, radius: 0.055, wall_height: 0.050, success_height: 0.070, rgba: [0.35, 0.35, 0.38, 1], split: test}
  basket: {phrase: basket, preposition: "in", shape: rect,  half_extents: [0.055, 0.055], wall_height: 0.055, success_height: 0.075, rgba: [0.75, 0.60, 0.35, 1], split: test}

# Distractors default to the next two training objects after the target (cyclically).
pairs:
  - {object: duck,       container: bowl,   split: train}
  - {object: cube,       container: box,    split: train}
  - {object: lego,       container: plate,  split: train}
  - {object: teddy,      container: tray,   split: train}
  - {object: block,      container: bowl,   split: train}
  - {object: pink_rock,  container: box,    split: train}
  - {object: green_gem,  container: plate,  split: train}
  - {object: orange_nut, container: tray,   split: train}
  # held out: new combinations of seen objects and containers
  - {object: duck,       container: box,    split: test}
  - {object: teddy,      container: bowl,   split: test}
  - {object: cube,       container: plate,  split: test}
  # held out: new objects
  - {object: mug,          container: bowl, split: test}
  - {object: cyan_stone,   container: box,  split: test}
  - {object: purple_shell, container: tray, split: test}
  # held out: new containers
  - {object: duck,       container: pot,    split: test}
  - {object: cube,       container: basket, split: test}
  - {object: lego,       container: pot,    split: test}
