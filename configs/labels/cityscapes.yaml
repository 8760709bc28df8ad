# Cityscapes, the 19 evaluated classes in train-id order (gtFine labelIds are mapped to these by
# the reader; every other labelId is ignored).
name: cityscapes
classes: [road, sidewalk, building, wall, fence, pole, traffic_light, traffic_sign, vegetation,
          terrain, sky, person, rider, car, truck, bus, train, motorcycle, bicycle]
