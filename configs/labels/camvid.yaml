# CamVid, 11 classes (Brostow et al. 2008). Label id 11 (void) is ignored in loss and metrics.
name: camvid
classes: [sky, building, pole, road, pavement, tree, sign_symbol, fence, car, pedestrian, bicyclist]
ignore_ids: [11]
