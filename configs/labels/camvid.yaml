# CamVid, 11 classes (Brostow et al. 2008). Label id 11 (void) is ignored in loss and metrics.
name: camvid
classes: [sky, building, pole, road, pavement, tree, sign_symbol, fence, car, pedestrian, bicyclist]
ignore_ids: [11]
# A network trained on streets is believed only outdoors: indoors it calls a kitchen floor
# "road" and cupboards "sign_symbol" (29 % of the sample's pixels).
scenes: {sky: [outdoor], building: [outdoor], pole: [outdoor], road: [outdoor],
         pavement: [outdoor], tree: [outdoor], sign_symbol: [outdoor], fence: [outdoor],
         car: [outdoor], pedestrian: [outdoor], bicyclist: [outdoor]}
dynamic: [car, pedestrian, bicyclist]
# Countable: their labelled map points make objects (road, sky, building are stuff).
things: [pole, tree, sign_symbol, car, pedestrian, bicyclist]
# The data set's own colours.
colours: {sky: [128, 128, 128], building: [128, 0, 0], pole: [192, 192, 128], road: [128, 64, 128],
          pavement: [0, 0, 192], tree: [128, 128, 0], sign_symbol: [192, 128, 128],
          fence: [64, 64, 128], car: [64, 0, 128], pedestrian: [64, 64, 0], bicyclist: [0, 128, 192]}
