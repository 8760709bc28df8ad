"""Segmentation: model structure, data set readers on generated fixtures, metrics, weights,
augmentation, training/resume, ONNX export and ONNX Runtime inference."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from semnav.errors import ConfigError, SourceError
from semnav.segmentation.classes import UNCLASSIFIED, ClassTable, load_class_table
from semnav.segmentation.metrics import ConfusionMatrix

torch = pytest.importorskip("torch")

CAMVID = load_class_table("camvid")


def _camvid_fixture(root: Path, n: int = 4, size=(48, 64)) -> Path:
    rng = np.random.default_rng(0)
    for split in ("train", "val"):
        (root / split / "images").mkdir(parents=True)
        (root / split / "labels").mkdir(parents=True)
        for i in range(n):
            label = np.zeros(size, np.uint8)
            label[:, size[1] // 2 :] = 3  # road on the right half
            label[: size[0] // 4] = 0  # sky on top
            label[-2:] = 11  # void
            image = np.zeros((*size, 3), np.uint8)
            image[label == 0] = (120, 160, 230)
            image[label == 3] = (90, 90, 90)
            image = np.clip(image + rng.integers(0, 20, image.shape), 0, 255).astype(np.uint8)
            Image.fromarray(image).save(root / split / "images" / f"f{i}.png")
            Image.fromarray(label).save(root / split / "labels" / f"f{i}.png")
    return root


def test_model_has_seven_stages_and_more_layers_than_enet():
    from semnav.segmentation.model import ENetS, count_flops, count_parameters

    enet, ours = ENetS(11, repeated_stages=1), ENetS(11, repeated_stages=3)
    assert len(ours.encoder) == 4  # stages 2-5 (stage 2 follows its downsampling bottleneck)
    assert count_parameters(ours) > count_parameters(enet)
    assert count_flops(ours, 64, 64) > count_flops(enet, 64, 64) > 0
    out = ours(torch.zeros(2, 3, 48, 64))
    assert out.shape == (2, 11, 48, 64)


def test_channels_are_configurable_and_checked():
    from semnav.segmentation.model import ENetS, count_flops

    half, full = ENetS(11, channels=(8, 32, 64)), ENetS(11)
    assert half.initial.conv.out_channels == 5 and full.initial.conv.out_channels == 13
    assert count_flops(half, 64, 64) < count_flops(full, 64, 64) / 3
    assert half(torch.zeros(1, 3, 48, 64)).shape == (1, 11, 48, 64)
    for bad in ((4, 32, 64), (8, 30, 64), (16, 8, 64)):
        with pytest.raises(ValueError, match="channels"):
            ENetS(11, channels=bad)


def test_export_form_is_the_same_function():
    from semnav.segmentation.model import ENetS, LabelsAndConfidence, for_export
    from torch import nn

    torch.manual_seed(0)
    model = ENetS(5, repeated_stages=1, channels=(8, 32, 64))
    for module in model.modules():  # slopes of both signs and above one, not just the init value
        if isinstance(module, nn.PReLU):
            module.weight.data = torch.randn_like(module.weight)
    model.train()
    with torch.no_grad():
        model(torch.randn(2, 3, 32, 48))  # realistic batch-norm statistics
    model.eval()
    import copy

    exported = for_export(copy.deepcopy(model))
    assert not any(isinstance(m, nn.PReLU) for m in exported.modules())
    x = torch.randn(2, 3, 32, 48)
    with torch.no_grad():
        logits = model(x)
        torch.testing.assert_close(exported(x), logits, rtol=1e-4, atol=1e-4)
        labels, confidence = LabelsAndConfidence(model)(x)
    probabilities = torch.softmax(logits, dim=1)
    # float32 rounding of two softmax forms: random inputs (unseeded) gave up to 4e-5 relative.
    torch.testing.assert_close(confidence, probabilities.max(dim=1).values, rtol=1e-4, atol=1e-5)
    assert torch.equal(labels.long(), logits.argmax(dim=1))


def test_metrics_match_a_hand_computed_case():
    truth = np.array([[0, 0, 1, 1], [2, 2, UNCLASSIFIED, 1]], np.uint8)
    pred = np.array([[0, 1, 1, 1], [2, 0, 2, UNCLASSIFIED]], np.uint8)
    c = ConfusionMatrix(3)
    c.update(truth, pred)
    m = c.metrics()
    # class 0: tp 1, fp 1 (a 2 predicted 0), fn 1 -> 1/3; class 1: tp 2, fp 1, fn 1 (missed as
    # unclassified) -> 2/4; class 2: tp 1, fp 0, fn 1 -> 1/2. The ignored pixel drops out.
    np.testing.assert_allclose(m.iou, [1 / 3, 0.5, 0.5])
    assert m.mean_iou == pytest.approx((1 / 3 + 0.5 + 0.5) / 3)
    assert m.pixel_accuracy == pytest.approx(4 / 7)


def test_class_absent_everywhere_is_not_averaged():
    c = ConfusionMatrix(3)
    c.update(np.zeros((2, 2), np.uint8), np.zeros((2, 2), np.uint8))
    m = c.metrics()
    assert np.isnan(m.iou[1]) and m.mean_iou == 1.0


def test_enet_class_weights():
    from semnav.segmentation.datasets import Sample, enet_class_weights

    label = np.array([[0, 0, 0, 1]], np.uint8)
    w = enet_class_weights([Sample("a", np.zeros((1, 4, 3), np.uint8), label)], 2)
    np.testing.assert_allclose(w, [1 / np.log(1.02 + 0.75), 1 / np.log(1.02 + 0.25)], rtol=1e-6)


def test_augment_keeps_labels_and_size():
    from semnav.segmentation.augment import augment

    image = np.zeros((60, 80, 3), np.uint8)
    label = np.full((60, 80), 4, np.uint8)
    out_image, out_label = augment(image, label, (32, 40), np.random.default_rng(1))
    assert out_image.shape == (32, 40, 3) and out_label.shape == (32, 40)
    assert set(np.unique(out_label)) <= {4, UNCLASSIFIED}


def test_camvid_reader_and_missing_label(tmp_path: Path):
    from semnav.segmentation.datasets import CamVid

    root = _camvid_fixture(tmp_path / "camvid")
    sample = CamVid(root, "train", CAMVID)[0]
    assert sample.image.shape == (48, 64, 3)
    assert sample.label[-1, 0] == UNCLASSIFIED  # void is ignored
    assert sample.label[0, 0] == 0
    (root / "train" / "labels" / "f2.png").unlink()
    with pytest.raises(SourceError, match="have no label"):
        CamVid(root, "train", CAMVID)


def test_ade20k_and_cityscapes_layouts(tmp_path: Path):
    from semnav.segmentation.datasets import Ade20k, Cityscapes

    ade = tmp_path / "ADEChallengeData2016"
    (ade / "images" / "validation").mkdir(parents=True)
    (ade / "annotations" / "validation").mkdir(parents=True)
    Image.fromarray(np.zeros((8, 8, 3), np.uint8)).save(ade / "images" / "validation" / "a.jpg")
    Image.fromarray(np.array([[0, 1, 150, 151]] * 8, np.uint8)[:, :4].repeat(2, 1)).save(
        ade / "annotations" / "validation" / "a.png"
    )
    table = ClassTable(name="ade", classes=[f"c{i}" for i in range(150)])
    label = Ade20k(ade, "validation", table)[0].label
    assert list(label[0, ::2]) == [UNCLASSIFIED, 0, 149, UNCLASSIFIED]

    cs = tmp_path / "cityscapes"
    (cs / "leftImg8bit" / "val" / "ulm").mkdir(parents=True)
    (cs / "gtFine" / "val" / "ulm").mkdir(parents=True)
    Image.fromarray(np.zeros((4, 4, 3), np.uint8)).save(
        cs / "leftImg8bit" / "val" / "ulm" / "ulm_1_leftImg8bit.png"
    )
    Image.fromarray(np.array([[7, 26, 0, 33]] * 4, np.uint8)).save(
        cs / "gtFine" / "val" / "ulm" / "ulm_1_gtFine_labelIds.png"
    )
    table = ClassTable(name="cs", classes=[f"c{i}" for i in range(19)])
    assert list(Cityscapes(cs, "val", table)[0].label[0]) == [0, 13, UNCLASSIFIED, 18]


def test_sun_rgbd_and_nyuv2_files(tmp_path: Path):
    import h5py
    from scipy.io import savemat
    from semnav.segmentation.datasets import NyuV2Labelled, SunRgbd

    scene = tmp_path / "sun" / "kv1" / "scene1"
    (scene / "image").mkdir(parents=True)
    Image.fromarray(np.zeros((4, 6, 3), np.uint8)).save(scene / "image" / "x.jpg")
    savemat(scene / "seg.mat", {"seglabel": np.array([[0, 1, 2, 3, 4, 5]] * 4)})
    table = ClassTable(name="t", classes=["a", "b", "c"])
    assert list(SunRgbd(tmp_path / "sun", table)[0].label[0]) == [
        UNCLASSIFIED,
        0,
        1,
        2,
        UNCLASSIFIED,
        UNCLASSIFIED,
    ]

    path = tmp_path / "nyu.mat"
    with h5py.File(path, "w") as f:  # MATLAB v7.3 stores arrays transposed
        f["images"] = np.zeros((2, 3, 6, 4), np.uint8)
        f["labels"] = np.tile(np.arange(6, dtype=np.uint16)[:, None], (2, 1, 4))
    nyu = NyuV2Labelled(path, table)
    s = nyu[1]
    assert s.image.shape == (4, 6, 3)
    assert list(s.label[0]) == [UNCLASSIFIED, 0, 1, 2, UNCLASSIFIED, UNCLASSIFIED]
    with pytest.raises(SourceError, match="not found"):
        NyuV2Labelled(tmp_path / "missing.mat", table)


def test_instance_norm_removes_an_images_contrast_and_colour_cast_and_exports(tmp_path: Path):
    from semnav.segmentation.export import agreement, export_onnx
    from semnav.segmentation.model import ENetS, InstanceBatchNorm
    from semnav.segmentation.train import TrainConfig, train

    torch.manual_seed(0)
    norm = InstanceBatchNorm(8).eval()
    x = torch.randn(2, 8, 12, 16)
    # A per-image gain and offset per channel (another exposure, another white balance): the
    # instance half does not see it, the batch half (running statistics) does.
    cast = x * torch.rand(2, 8, 1, 1).add(0.5) + torch.randn(2, 8, 1, 1)
    with torch.no_grad():
        a, b = norm(x), norm(cast)
    torch.testing.assert_close(a[:, :4], b[:, :4], rtol=1e-3, atol=1e-3)
    assert not torch.allclose(a[:, 4:], b[:, 4:], atol=1e-2)

    model = ENetS(5, repeated_stages=0, channels=(8, 16, 32), instance_norm=True)
    assert sum(isinstance(m, InstanceBatchNorm) for m in model.modules()) == 5  # initial + 4
    assert not any(
        isinstance(m, InstanceBatchNorm) for m in ENetS(5, channels=(8, 16, 32)).modules()
    )

    root = _camvid_fixture(tmp_path / "camvid")
    common = {"data": root, "out": tmp_path / "run", "batch_size": 2, "crop": (48, 64),
              "repeated_stages": 0, "channels": (8, 16, 32), "workers": 0}  # fmt: skip
    train(TrainConfig(**common, epochs=1, instance_norm=True))
    with pytest.raises(ConfigError, match="instance_norm = True, not False"):
        train(TrainConfig(**common, epochs=2))
    onnx_path = export_onnx(tmp_path / "run" / "last.pt", tmp_path / "m.onnx", height=48, width=64)
    images = [
        np.asarray(Image.open(p).convert("RGB"))
        for p in sorted((root / "val" / "images").iterdir())
    ]
    assert agreement(tmp_path / "run" / "last.pt", onnx_path, images) >= 0.999


def test_train_resume_export_and_onnx_inference(tmp_path: Path):
    from semnav.segmentation.export import agreement, export_onnx
    from semnav.segmentation.segmenter import OnnxSegmenter
    from semnav.segmentation.train import TrainConfig, train

    root = _camvid_fixture(tmp_path / "camvid")
    config = TrainConfig(
        data=root,
        out=tmp_path / "run",
        epochs=1,
        batch_size=2,
        crop=(48, 64),
        repeated_stages=1,
        channels=(8, 32, 64),
        workers=0,
    )
    first = train(config)
    assert first["epoch"] == 0 and np.isfinite(first["loss"])
    config.epochs = 2
    second = train(config)  # resumes from last.pt: only epoch 1 runs
    assert second["epoch"] == 1
    log = [
        json.loads(line) for line in (tmp_path / "run" / "train_log.jsonl").read_text().splitlines()
    ]
    assert [r["epoch"] for r in log] == [0, 1]

    onnx_path = export_onnx(tmp_path / "run" / "last.pt", tmp_path / "m.onnx", height=48, width=64)
    images = [
        np.asarray(Image.open(p).convert("RGB"))
        for p in sorted((root / "val" / "images").iterdir())
    ]
    assert agreement(tmp_path / "run" / "last.pt", onnx_path, images) >= 0.999

    segmenter = OnnxSegmenter(onnx_path, CAMVID, threads=1)
    assert json.loads(segmenter.session.get_modelmeta().custom_metadata_map["semnav.channels"]) == [
        8,
        32,
        64,
    ]
    frame = np.zeros((64, 96, 3), np.uint8)  # larger than the model: centre crop
    labels, confidence = segmenter.segment(frame)
    assert labels.shape == (64, 96) and labels.dtype == np.uint8
    assert (labels[:, :16] == UNCLASSIFIED).all() and (labels[:8] == UNCLASSIFIED).all()
    assert (labels[8:56, 16:80] < 11).all()
    assert (confidence[:, :16] == 0).all() and (confidence[8:56, 16:80] > 0).all()

    with pytest.raises(SourceError, match="uint8"):
        segmenter.segment(frame.astype(np.float32))
    with pytest.raises(SourceError, match="smaller"):
        segmenter.segment(np.zeros((32, 32, 3), np.uint8))
    with pytest.raises(ConfigError, match="do not match"):
        OnnxSegmenter(onnx_path, ClassTable(name="other", classes=["a", "b"]))
    corrupt = tmp_path / "corrupt.onnx"
    corrupt.write_bytes(b"not a model")
    with pytest.raises(SourceError, match="not a loadable ONNX model"):
        OnnxSegmenter(corrupt)
    with pytest.raises(SourceError, match="not found"):
        OnnxSegmenter(tmp_path / "absent.onnx")


def test_every_layout_gives_training_and_validation_sets(tmp_path: Path):
    from scipy.io import savemat

    from semnav.segmentation.datasets import train_and_val
    from semnav.segmentation.train import TrainConfig, train

    city = tmp_path / "cityscapes"
    for split in ("train", "val"):
        for k in range(2):
            (city / "leftImg8bit" / split / "bonn").mkdir(parents=True, exist_ok=True)
            (city / "gtFine" / split / "bonn").mkdir(parents=True, exist_ok=True)
            stem = f"bonn_{k:06d}_000019"
            image = np.random.default_rng(k).integers(0, 255, (48, 64, 3), dtype=np.uint8)
            Image.fromarray(image).save(
                city / "leftImg8bit" / split / "bonn" / f"{stem}_leftImg8bit.png"
            )
            label = np.full((48, 64), 7, np.uint8)  # road
            label[:, 32:] = 26  # car
            Image.fromarray(label).save(
                city / "gtFine" / split / "bonn" / f"{stem}_gtFine_labelIds.png"
            )
    train_set, val_set = train_and_val("cityscapes", city, load_class_table("cityscapes"))
    assert len(train_set) == len(val_set) == 2
    assert set(np.unique(val_set[0].label)) == {0, 13}

    sun = tmp_path / "sunrgbd"
    for k in range(12):
        (sun / f"scene{k:02d}" / "image").mkdir(parents=True)
        Image.fromarray(np.zeros((6, 8, 3), np.uint8)).save(
            sun / f"scene{k:02d}" / "image" / "a.jpg"
        )
        savemat(sun / f"scene{k:02d}" / "seg.mat", {"seglabel": np.full((6, 8), 2, np.uint16)})
    train_set, val_set = train_and_val("sunrgbd", sun, CAMVID)
    assert (len(train_set), len(val_set)) == (11, 1) and val_set[0].name == "scene09"
    with pytest.raises(ValueError, match="unknown data set"):
        train_and_val("voc", sun, CAMVID)

    config = TrainConfig(
        data=city,
        out=tmp_path / "run",
        dataset="cityscapes",
        epochs=1,
        batch_size=2,
        crop=(48, 64),
        repeated_stages=0,
        channels=(8, 16, 32),
        workers=0,
    )
    record = train(config)
    assert record["epoch"] == 0 and 0.0 <= record["val_miou"] <= 1.0


def test_segmentation_commands_end_to_end(tmp_path: Path):
    from typer.testing import CliRunner

    from semnav.cli import app

    runner = CliRunner()
    root = _camvid_fixture(tmp_path / "camvid")
    common = ["--data", str(root), "--out", str(tmp_path / "run"), "--epochs", "1"]
    small = ["--batch-size", "2", "--crop-height", "48", "--crop-width", "64", "--workers", "0"]
    bad = runner.invoke(app, ["train-seg", *common, *small, "--channels", "8,32"])
    assert bad.exit_code == 2 and "three comma-separated integers" in bad.output
    bad = runner.invoke(app, ["train-seg", *common, *small, "--channels", "6,32,64"])
    assert bad.exit_code == 2 and "channels" in bad.output
    trained = runner.invoke(
        app, ["train-seg", *common, *small, "--channels", "8,16,32", "--repeated-stages", "0"]
    )
    assert trained.exit_code == 0, trained.output
    onnx_path = tmp_path / "m.onnx"
    exported = runner.invoke(
        app,
        [
            "export-seg",
            str(tmp_path / "run" / "last.pt"),
            str(onnx_path),
            "--height",
            "48",
            "--width",
            "64",
            "--check-data",
            str(root),
        ],
    )
    assert exported.exit_code == 0, exported.output
    assert "agree on 100" in exported.output or "agree on 99.9" in exported.output
    evaluated = runner.invoke(
        app, ["eval-seg", str(onnx_path), "--data", str(root), "--out", str(tmp_path / "eval")]
    )
    assert evaluated.exit_code == 0, evaluated.output
    metrics = json.loads((tmp_path / "eval" / "metrics.json").read_text())
    assert 0.0 <= metrics["mean_iou"] <= 1.0
    bad = runner.invoke(app, ["eval-seg", str(onnx_path), "--data", str(root), "--split", "test"])
    assert bad.exit_code == 2 and "expected val or train" in bad.output


def test_class_table_errors(tmp_path: Path):
    with pytest.raises(ConfigError, match="not found"):
        load_class_table("no-such-table")
    bad = tmp_path / "t.yaml"
    bad.write_text("name: x\nclasses: []\n")
    with pytest.raises(ConfigError):
        load_class_table(bad)


def _sequence_fixture(root: Path) -> Path:
    """CamVid layout whose names carry sequences: train = A (3), B (2); val = A (2), C (1)."""
    names = {"train": ["A_1", "A_2", "A_3", "B_1", "B_2"], "val": ["A_4", "A_5", "C_1"]}
    for split, stems in names.items():
        (root / split / "images").mkdir(parents=True)
        (root / split / "labels").mkdir(parents=True)
        for stem in stems:
            label = np.full((16, 24), 3, np.uint8)
            label[:4] = 0
            Image.fromarray(np.zeros((16, 24, 3), np.uint8)).save(
                root / split / "images" / f"{stem}.png"
            )
            Image.fromarray(label).save(root / split / "labels" / f"{stem}.png")
    return root


def test_split_by_sequence_holds_out_whole_sequences(tmp_path: Path):
    from semnav.segmentation.datasets import sequence_of, split_by_sequence

    root = _sequence_fixture(tmp_path / "camvid")
    assert sequence_of("0016E5_07965") == "0016E5"
    train, held = split_by_sequence("camvid", root, CAMVID, ["A"])
    # Both folders are pooled: B from train, C from val train; A from both is held out.
    assert sorted(train[i].name for i in range(len(train))) == ["B_1", "B_2", "C_1"]
    assert sorted(held[i].name for i in range(len(held))) == ["A_1", "A_2", "A_3", "A_4", "A_5"]
    with pytest.raises(ConfigError, match="no such sequence.*it has A, B, C"):
        split_by_sequence("camvid", root, CAMVID, ["D"])
    with pytest.raises(ConfigError, match="nothing to train on"):
        split_by_sequence("camvid", root, CAMVID, ["A", "B", "C"])
    with pytest.raises(ConfigError, match="no sequences"):
        split_by_sequence("ade20k", root, CAMVID, ["A"])


def test_strong_augmentation_and_rare_crops():
    from semnav.segmentation.augment import Augmentation, augment

    image = np.full((60, 80, 3), 128, np.uint8)
    label = np.full((60, 80), 3, np.uint8)
    label[50, 75] = 2  # one pole pixel in a corner
    rng = np.random.default_rng(0)
    rare = Augmentation(scale_range=(1.0, 1.0), rare_crop=1.0, rare=(2,))
    for _ in range(20):  # every crop centred on a rare pixel holds it
        _, out_label = augment(image, label, (20, 20), rng, augmentation=rare)
        assert (out_label == 2).any()
    hits = sum(
        (augment(image, label, (20, 20), rng, augmentation=Augmentation((1.0, 1.0)))[1] == 2).any()
        for _ in range(40)
    )
    assert hits < 20  # a uniform crop mostly misses it
    strong = Augmentation(scale_range=(0.5, 2.0), strong=True)
    changed = 0
    for _ in range(20):
        out_image, out_label = augment(image, label, (32, 40), rng, augmentation=strong)
        assert out_image.shape == (32, 40, 3) and out_label.shape == (32, 40)
        assert set(np.unique(out_label)) <= {2, 3, UNCLASSIFIED}  # rotation fills with ignore
        changed += int(np.abs(out_image.astype(int) - 128).max() > 0)
    assert changed >= 15


def test_rare_classes_read_back_from_enet_weights():
    from semnav.segmentation.datasets import Sample, enet_class_weights
    from semnav.segmentation.train import rare_classes

    label = np.zeros((10, 100), np.uint8)
    label[:, :1] = 1  # 1 %
    label[:, 1:6] = 2  # 5 %
    w = enet_class_weights([Sample("a", np.zeros((10, 100, 3), np.uint8), label)], 3)
    assert rare_classes(w) == (1,)


def test_sequence_held_out_training_and_evaluation(tmp_path: Path):
    from typer.testing import CliRunner

    from semnav.cli import app

    runner = CliRunner()
    root = _sequence_fixture(tmp_path / "camvid")
    run = tmp_path / "run"
    trained = runner.invoke(
        app,
        ["train-seg", "--data", str(root), "--out", str(run), "--epochs", "1", "--batch-size",
         "1", "--crop-height", "16", "--crop-width", "24", "--workers", "0", "--channels",
         "8,16,32", "--repeated-stages", "0", "--hold-out", "A", "--strong-augmentation",
         "--rare-crop", "0.5", "--scale-min", "0.9", "--scale-max", "1.1"],
    )  # fmt: skip
    assert trained.exit_code == 0, trained.output
    checkpoint = torch.load(run / "last.pt", weights_only=True)
    assert checkpoint["config"]["hold_out"] == ["A"]
    onnx_path = tmp_path / "m.onnx"
    exported = runner.invoke(
        app, ["export-seg", str(run / "last.pt"), str(onnx_path), "--height", "16", "--width", "24"]
    )
    assert exported.exit_code == 0, exported.output
    evaluated = runner.invoke(
        app, ["eval-seg", str(onnx_path), "--data", str(root), "--out", str(tmp_path / "eval")]
    )
    assert evaluated.exit_code == 0, evaluated.output
    assert "val folder (A, C; sequences the model was trained on: C)" in evaluated.output
    assert "held-out sequences A (never seen in training)" in evaluated.output
    metrics = json.loads((tmp_path / "eval" / "metrics.json").read_text())
    assert metrics["held_out"]["sequences"] == ["A"] and metrics["held_out"]["images"] == 5
    assert metrics["held_out_by_model"] == ["A"]
    other = runner.invoke(app, ["eval-seg", str(onnx_path), "--data", str(root), "--hold-out", "B"])
    assert other.exit_code == 0 and "NOT held out by this model" in other.output
    bad = runner.invoke(
        app,
        ["train-seg", "--data", str(root), "--out", str(tmp_path / "bad"), "--hold-out", "Z"],
    )
    assert bad.exit_code == 2 and "no such sequence" in bad.output
    bad = runner.invoke(
        app,
        ["train-seg", "--data", str(root), "--out", str(tmp_path / "bad"), "--scale-min", "2"],
    )
    assert bad.exit_code == 2 and "scale range" in bad.output


def test_basic_augmentation_draws_the_same_numbers_whatever_the_rare_classes():
    from semnav.segmentation.augment import Augmentation, augment

    rng = np.random.default_rng(0)
    image = rng.integers(0, 255, (60, 80, 3), dtype=np.uint8)
    label = rng.integers(0, 11, (60, 80), dtype=np.uint8)
    plain = augment(image, label, (32, 40), np.random.default_rng(5))
    with_rare = augment(
        image, label, (32, 40), np.random.default_rng(5), augmentation=Augmentation(rare=(2,))
    )
    np.testing.assert_array_equal(plain[0], with_rare[0])
    np.testing.assert_array_equal(plain[1], with_rare[1])


def test_resuming_with_other_run_settings_is_refused(tmp_path: Path):
    from semnav.segmentation.train import TrainConfig, train

    root = _sequence_fixture(tmp_path / "camvid")
    common = dict(data=root, out=tmp_path / "run", epochs=1, batch_size=1, crop=(16, 24),
                  repeated_stages=0, channels=(8, 16, 32), workers=0)  # fmt: skip
    train(TrainConfig(**common, hold_out=("A",)))
    with pytest.raises(ConfigError, match="hold_out = \\['A'\\], not \\['B'\\]"):
        train(TrainConfig(**{**common, "epochs": 2}, hold_out=("B",)))
    with pytest.raises(ConfigError, match="strong_augmentation"):
        train(TrainConfig(**{**common, "epochs": 2}, hold_out=("A",), strong_augmentation=True))
    assert train(TrainConfig(**{**common, "epochs": 2}, hold_out=("A",)))["epoch"] == 1


def test_distillation_loss_is_zero_at_the_teacher_and_pulls_a_student_to_it():
    torch = pytest.importorskip("torch")
    from semnav.segmentation.train import distillation_loss

    teacher = torch.randn(2, 11, 4, 5, generator=torch.Generator().manual_seed(0)) * 3
    assert float(distillation_loss(teacher, teacher, 2.0)) == pytest.approx(0.0, abs=1e-6)
    assert float(distillation_loss(teacher + 7.0, teacher, 2.0)) == pytest.approx(0.0, abs=1e-5)
    student = torch.zeros_like(teacher, requires_grad=True)
    first = float(distillation_loss(student, teacher, 2.0).detach())
    optimiser = torch.optim.Adam([student], lr=0.1)
    for _ in range(400):
        optimiser.zero_grad()
        distillation_loss(student, teacher, 2.0).backward()
        optimiser.step()
    assert float(distillation_loss(student, teacher, 2.0).detach()) < 0.01 * first
    assert bool((student.argmax(1) == teacher.argmax(1)).all())


def test_a_student_distils_from_a_teacher_held_out_alike(tmp_path: Path):
    from semnav.segmentation.train import TrainConfig, train

    root = _sequence_fixture(tmp_path / "camvid")
    common = {"data": root, "epochs": 1, "batch_size": 1, "crop": (16, 24), "repeated_stages": 0,
              "workers": 0, "channels": (8, 16, 32)}  # fmt: skip
    wide = {**common, "channels": (16, 32, 64)}
    train(TrainConfig(**wide, out=tmp_path / "teacher", hold_out=("A",)))
    student = TrainConfig(**common, out=tmp_path / "student", hold_out=("A",),
                          teacher=tmp_path / "teacher", distill_weight=0.7)  # fmt: skip
    record = train(student)
    assert np.isfinite(record["loss"]) and 0 <= record["val_miou"] <= 1
    alone = train(student.model_copy(update={"teacher": None, "out": tmp_path / "alone"}))
    assert record["loss"] != pytest.approx(alone["loss"], rel=1e-3)  # the teacher's term counts
    # A teacher that saw the held-out sequence would leak it into the student's "unseen" figure.
    train(TrainConfig(**wide, out=tmp_path / "plain"))
    leaky = TrainConfig(**common, out=tmp_path / "leaky", hold_out=("A",),
                        teacher=tmp_path / "plain" / "last.pt")  # fmt: skip
    with pytest.raises(ConfigError, match="teacher trained on A, which this run holds out"):
        train(leaky)
    # ...and one that held out A, for a student validated on the val folder, trained on it.
    no_hold_out = TrainConfig(**common, out=tmp_path / "s3", teacher=tmp_path / "teacher")
    with pytest.raises(ConfigError, match="would include this run's validation images"):
        train(no_hold_out)
    assert not no_hold_out.out.exists()  # refused before anything was written
    # Class weights left by another run in a folder without a checkpoint are not reused.
    no_hold_out.out.mkdir()
    (no_hold_out.out / "class_weights.json").write_text(json.dumps([9.0] * 11))
    train(no_hold_out.model_copy(update={"teacher": None}))
    assert json.loads((no_hold_out.out / "class_weights.json").read_text()) != [9.0] * 11
    with pytest.raises(SourceError, match="checkpoint not found"):
        train(TrainConfig(**common, out=tmp_path / "s2", teacher=tmp_path / "none.pt"))
    # Resuming: the teacher is known by its file, however the path is spelled; another is refused.
    again = student.model_copy(update={"epochs": 2, "teacher": tmp_path / "teacher" / "last.pt"})
    assert train(again)["epoch"] == 1
    train(TrainConfig(**wide, out=tmp_path / "teacher2", hold_out=("A",), seed=1))
    with pytest.raises(ConfigError, match="trained with another teacher file"):
        train(again.model_copy(update={"epochs": 3, "teacher": tmp_path / "teacher2"}))
    with pytest.raises(ConfigError, match="trained with another teacher file, not with no"):
        train(again.model_copy(update={"epochs": 3, "teacher": None}))


def test_a_killed_data_loader_is_reported_as_resumable_not_as_a_bug(tmp_path: Path, monkeypatch):
    # The kernel's OOM killer (or a signal) ending a loader worker is not a semnav bug.
    from semnav.segmentation import train as train_module

    from tests.unit.test_bad_input import assert_clear_error, cli

    def killed(*_args, **_kwargs):
        raise RuntimeError("DataLoader worker (pid 4242) is killed by signal: Killed. ")

    monkeypatch.setattr(train_module, "train", killed)
    root = _sequence_fixture(tmp_path / "camvid")
    result = cli("train-seg", "--data", root, "--out", tmp_path / "run", "--epochs", "1")
    assert_clear_error(
        result, "is killed by signal", "run the same command again", "from the start"
    )
    assert "semnav bug" not in result.output


def test_a_network_behind_the_keyframes_says_so_once_and_counts_the_rest(caplog):
    import logging
    import threading

    from semnav.segmentation.keyframes import KeyframeSegmentation

    release = threading.Event()
    delivered: list[int] = []

    class Slow:
        def segment(self, rgb):
            release.wait(5.0)
            return np.zeros(rgb.shape[:2], np.uint8), np.ones(rgb.shape[:2], np.float32)

    caplog.set_level(logging.WARNING, logger="semnav.segmentation")
    labeller = KeyframeSegmentation(Slow(), lambda k, *_: delivered.append(k) or True, queue_size=2)
    for k in range(10):  # the first goes to the worker, two wait, the oldest waiting go
        labeller.submit(k, np.zeros((8, 8, 3), np.uint8))
    release.set()
    labeller.close(wait=True)
    behind = [r for r in caplog.records if "is behind" in r.getMessage()]
    assert len(behind) == 1 and "counted in report.json" in behind[0].getMessage()
    dropped = labeller.stats.dropped
    assert dropped >= 6 and len(delivered) + dropped == 10 and delivered[-2:] == [8, 9]
    assert f"segmentation dropped {dropped} of 10 keyframes" in caplog.text
