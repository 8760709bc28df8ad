# What semnav says, in English. Every sentence comes from this table; to add a language, copy
# it (configs/guidance/LANG.yaml) and translate the right-hand sides.
language: en
espeak_voice: en-us   # espeak-ng -v; `espeak-ng --voices` lists them
decimal: "."
# Bearing sectors: the largest |bearing| in degrees (from the body's heading) of each word.
sectors: {ahead: 20, front: 60, side: 120, back: 160}
directions:
  ahead: ahead
  front-left: front-left
  front-right: front-right
  left: left
  right: right
  behind-left: behind left
  behind-right: behind right
  behind: behind
units:
  metres: {one: "{n} metre", many: "{n} metres"}
  feet: {one: "{n} foot", many: "{n} feet"}
  steps: {one: "{n} step", many: "{n} steps"}
templates:
  object: "{name}, {direction}, {distance}"
  object_clock: "{name} at {hour} o'clock, {distance}"
  warning: "{name}, {direction}, {distance}"
  path_clear: "path clear"
  tracking_lost: "position lost, guidance paused"
  tracking_back: "position found, guidance on"
  answer: "{name}, {distance}, at {hour} o'clock"
  answer_more: "{count} {plural}; the nearest {distance}, at {hour} o'clock"
  not_in_map: "no {query} in the map"
  no_pose: "{name} in the map, but the last position is unknown"
  unknown_question: "I can look for: {known}; or ask what is around"
  around: "around you: {items}"
  nothing_around: "nothing in the map within {distance}"
  ahead: "ahead: {items}"
  nothing_ahead: "nothing in the map ahead within {distance}"
  position_unknown: "the last position is unknown"
# Words of a question for everything near ("what is around me?"), whatever it is.
around: [around, near, nearby, close, here, surroundings]
# Words for whatever is there: with an "around" word they ask what is around.
anything: [thing, things, something, anything]
# Words for what is before the body (within 45 degrees): "what's in front of me?", "anything ahead?"
ahead: [ahead, in front of me, in front of us]
# Endings a question word may carry ("chairs", "boxes").
plural_endings: [s, es]
# What the map knows (navigation objects, hazards, learned classes), the words it is said with,
# and the words a question may use for it ("where is the door?"). "obstacle" asks for all that
# stands in the way of a cane or a head, as the guidance's warnings do.
names:
  obstacle: {say: obstacle, plural: obstacles, asks: [obstacle, box, thing, something]}
  overhang: {say: head-height obstacle, plural: head-height obstacles, asks: [overhang, obstacle]}
  drop-off: {say: drop-off, plural: drop-offs, asks: [drop, drop-off, edge]}
  low ceiling: {say: low ceiling, plural: low ceilings, asks: [ceiling, beam, shelf, obstacle]}
  table-height surface:
    say: table-height surface
    plural: table-height surfaces
    asks: [table, counter, desk, worktop, surface, obstacle]
  seat: {say: seat, plural: seats, asks: [seat, chair, bench, sofa, couch, stool, sit, obstacle]}
  doorway: {say: doorway, plural: doorways, asks: [door, doorway, entrance, exit, opening]}
  stairs up: {say: stairs up, plural: stairs up, asks: [stairs, staircase, upstairs]}
  stairs down: {say: stairs down, plural: stairs down, asks: [stairs, staircase, downstairs]}
  steps down: {say: steps down, plural: steps down, asks: [stairs, steps, step, staircase]}
  step up: {say: step up, plural: steps up, asks: [step, kerb, curb]}
  # Learned classes (CamVid's table); said only where the class table lets them be believed.
  car: {say: car, plural: cars, asks: [car, vehicle]}
  pedestrian: {say: person, plural: people, asks: [person, people, pedestrian]}
  bicyclist: {say: cyclist, plural: cyclists, asks: [cyclist, bicycle, bike]}
  pole: {say: pole, plural: poles, asks: [pole, post]}
  fence: {say: fence, plural: fences, asks: [fence]}
  tree: {say: tree, plural: trees, asks: [tree]}
  sign_symbol: {say: sign, plural: signs, asks: [sign]}
  building: {say: building, plural: buildings, asks: [building]}
  pavement: {say: pavement, plural: pavements, asks: [pavement, sidewalk]}
  road: {say: road, plural: roads, asks: [road, street]}
