# The UMH Elche campus world: a flat grass field centred on the thesis' reference, holding all of
# campus.osm plus a 20 m margin (the OSM extent is x -240..240 m, y -200..187 m).
# Buildings, roads, parkings and trees come from campus.osm (husky_sim/sim/osm_world.py).
osm: campus.osm
name: campus
size: [520.0, 440.0]
reference:
  latitude: 38.274883
  longitude: -0.685636
terrain:
  type: flat
  surface: grass
