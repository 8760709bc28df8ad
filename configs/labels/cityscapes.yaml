# Cityscapes, the 19 evaluated classes in train-id order (gtFine labelIds are mapped to these by
# the reader; every other labelId is ignored).
name: cityscapes
classes: [road, sidewalk, building, wall, fence, pole, traffic_light, traffic_sign, vegetation,
          terrain, sky, person, rider, car, truck, bus, train, motorcycle, bicycle]
# Street classes, believed only outdoors (see camvid.yaml).
scenes: {road: [outdoor], sidewalk: [outdoor], building: [outdoor], wall: [outdoor],
         fence: [outdoor], pole: [outdoor], traffic_light: [outdoor], traffic_sign: [outdoor],
         vegetation: [outdoor], terrain: [outdoor], sky: [outdoor], person: [outdoor],
         rider: [outdoor], car: [outdoor], truck: [outdoor], bus: [outdoor], train: [outdoor],
         motorcycle: [outdoor], bicycle: [outdoor]}
dynamic: [person, rider, car, truck, bus, train, motorcycle, bicycle]
things: [pole, traffic_light, traffic_sign, person, rider, car, truck, bus, train, motorcycle,
         bicycle]
