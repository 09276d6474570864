import json

import numpy as np
import pytest
import torch

from skillweave.core.validation import InvalidInputError
from skillweave.specify.bezier import bezier_path
from skillweave.specify.model import (
    SpecificationConfig,
    SpecificationData,
    SpecificationModel,
    colour_jitter,
    item_colour_jitter,
    item_labels,
)

torch.set_num_threads(1)
START, GOAL = np.array([0.08, 0.08]), np.array([0.92, 0.92])


def _toy(rng, n_scenes=6, per_scene=12):
    """Own-data style set: blank images, validity = the path bends up-left (user type 'left')."""
    images = rng.integers(0, 255, size=(n_scenes, 100, 100, 3), dtype=np.uint8)
    z = rng.uniform(0, 1, size=(n_scenes * per_scene, 2))
    scene = np.repeat(np.arange(n_scenes), per_scene)
    valid = z[:, 1] > z[:, 0]
    trajs = list(bezier_path(z, START, GOAL, 30))
    return images, scene, trajs, valid


def test_fit_predict_edit_sample_save_load(tmp_path):
    rng = np.random.default_rng(0)
    images, scene, trajs, valid = _toy(rng)
    cfg = SpecificationConfig(user_types=("left", "any"), steps=150, seed=0)
    data = SpecificationData.from_trajectories(images, scene, trajs, valid, ["left"] * len(valid), cfg)
    model = SpecificationModel(cfg).fit(data)
    test_z = rng.uniform(0.05, 0.95, size=(200, 2))
    test_z = test_z[np.abs(test_z[:, 1] - test_z[:, 0]) > 0.1]
    p = model.predict_proba(images[0], test_z, "left")
    assert p.shape == (len(test_z),) and ((p >= 0) & (p <= 1)).all()
    assert ((p > 0.5) == (test_z[:, 1] > test_z[:, 0])).mean() > 0.85
    start = np.array([[0.8, 0.2]])
    path = model.edit(images[0], start, "left", steps=30, lr=0.05)
    assert path.shape == (31, 1, 2)
    assert model.predict_proba(images[0], path[-1], "left")[0] > model.predict_proba(images[0], start, "left")[0]
    zs, bundle = model.sample_valid(images[0], "left", 50, rng)
    assert len(zs) > 0 and bundle.shape == (len(zs),)
    assert (zs[:, 1] > zs[:, 0]).mean() > 0.8
    blend = model.predict_proba(images[0], test_z, {"left": 0.5, "any": 0.5})
    assert blend.shape == p.shape
    model.save(tmp_path / "m")
    assert (tmp_path / "m" / "config.json").exists() and (tmp_path / "m" / "model.safetensors").exists()
    again = SpecificationModel.load(tmp_path / "m")
    np.testing.assert_allclose(again.predict_proba(images[0], test_z, "left"), p, atol=1e-6)
    traj_p = model.predict_trajectories(images[0], trajs[:3], "left")
    assert traj_p.shape == (3,)


def test_bad_input_is_explained():
    rng = np.random.default_rng(1)
    images, scene, trajs, valid = _toy(rng, 2, 3)
    cfg = SpecificationConfig(user_types=("left",), steps=2)
    with pytest.raises(InvalidInputError, match="start"):
        SpecificationData.from_trajectories(images, scene, [t + 0.1 for t in trajs], valid, ["left"] * 6, cfg)
    data = SpecificationData.from_trajectories(images, scene, trajs, valid, ["left"] * 6, cfg)
    model = SpecificationModel(cfg)
    with pytest.raises(InvalidInputError, match="unknown user type"):
        model.fit(SpecificationData(images, scene, data.z, valid, ["left"] * 5 + ["sloppy"]))
    with pytest.raises(InvalidInputError, match="shape"):
        model.predict_proba(images[:, :64, :64], data.z, "left")
    with pytest.raises(InvalidInputError, match="unknown user type"):
        model.predict_proba(images[0], data.z, "sloppy")
    with pytest.raises(InvalidInputError, match="augment"):
        SpecificationModel(SpecificationConfig(user_types=("left",), start=(0.0, 0.5), goal=(1.0, 0.5),
                                               steps=1)).fit(data)
    for variant, (a, b) in (("ae", (5.0, 0.0)), ("classifier", (0.0, 0.0))):
        c = SpecificationConfig(variant=variant)
        assert (c.alpha, c.beta) == (a, b)
    with pytest.raises(InvalidInputError, match="variant"):
        SpecificationConfig(variant="vae")


def test_keypoint_head_and_variants_train():
    rng = np.random.default_rng(2)
    images, scene, trajs, valid = _toy(rng, 3, 4)
    for head, variant in (("keypoints", "full"), ("flatten", "ae"), ("flatten", "classifier")):
        cfg = SpecificationConfig(user_types=("left",), steps=3, encoder_head=head, variant=variant)
        data = SpecificationData.from_trajectories(images, scene, trajs, valid, ["left"] * 12, cfg)
        model = SpecificationModel(cfg).fit(data)
        assert model.encode(images).shape == (3, 15)
        assert np.isfinite(model.predict_proba(images, data.z, "left", scene=data.scene)).all()
    cfg = SpecificationConfig(user_types=("left",), steps=3, path_layers=(1, 2, 3), path_blur=1, coord_channels=True,
                              z_dropout=0.5, hue_rotate=True, contrast_jitter=0.3)
    data = SpecificationData.from_trajectories(images, scene, trajs, valid, ["left"] * 12, cfg)
    model = SpecificationModel(cfg).fit(data)
    assert np.isfinite(model.predict_proba(images, data.z, "left", scene=data.scene)).all()
    assert np.isfinite(model.edit(images[0], data.z[:2], "left", steps=2)).all()
    with pytest.raises(InvalidInputError, match="encoder_head"):
        SpecificationModel(SpecificationConfig(encoder_head="pool"))


def _blob_scenes(rng, n_scenes, per_scene):
    """Grey table with two dark disks near the diagonal; valid = the Bézier path keeps clear of both."""
    yy, xx = np.mgrid[0:100, 0:100]
    px, py = (xx + 0.5) / 100, 1 - (yy + 0.5) / 100  # table coords, row 0 at the top
    images, zs, scene, valid = [], [], [], []
    for i in range(n_scenes):
        c = rng.uniform(0.25, 0.75, size=(2, 1)) + rng.uniform(-0.15, 0.15, size=(2, 2))
        img = np.full((100, 100, 3), 180, np.uint8)
        for ck in c:
            img[(px - ck[0]) ** 2 + (py - ck[1]) ** 2 < 0.07**2] = 40
        z = rng.uniform(0, 1, size=(per_scene, 2))
        pts = bezier_path(z, START, GOAL, 80)
        d = np.linalg.norm(pts[:, :, None] - c, axis=-1).min((1, 2))
        keep = np.abs(d - 0.12) > 0.03  # no borderline examples, like the demonstrators
        images.append(img)
        zs.append(z[keep])
        valid.append(d[keep] > 0.12)
        scene += [i] * int(keep.sum())
    return np.stack(images), np.array(scene), np.concatenate(zs), np.concatenate(valid)


def test_path_pooling_generalises_to_unseen_layouts():
    """C pools encoder maps along Bz⁻¹(z_θ): 'the path crosses the blob' transfers to new blob positions."""
    rng = np.random.default_rng(3)
    images, scene, z, valid = _blob_scenes(rng, 8, 16)
    cfg = SpecificationConfig(user_types=("avoid",), steps=200, seed=0, coord_channels=True)
    data = SpecificationData(images, scene, z, valid, ["avoid"] * len(z))
    model = SpecificationModel(cfg).fit(data)
    t_images, t_scene, t_z, t_valid = _blob_scenes(rng, 6, 30)
    acc = ((model.predict_proba(t_images, t_z, "avoid", scene=t_scene) > 0.5) == t_valid).mean()
    assert acc > 0.97  # the thesis head (path_points=0) reaches 0.94 here: it memorises layouts
    path = model.edit(t_images[0], t_z[t_scene == 0][:4], "avoid", steps=5)
    assert path.shape == (6, 4, 2) and np.isfinite(path).all()
    with pytest.raises(InvalidInputError, match="path_layers"):
        SpecificationModel(SpecificationConfig(path_layers=(4,)))


def test_smoothed_edit_escapes_flat_items():
    """Gaussian-smoothed editing (default) leaves blobs that the plain gradient of log C_s cannot."""
    rng = np.random.default_rng(5)
    images, scene, z, valid = _blob_scenes(rng, 8, 16)
    cfg = SpecificationConfig(user_types=("avoid",), steps=200, seed=0, coord_channels=True)
    model = SpecificationModel(cfg).fit(SpecificationData(images, scene, z, valid, ["avoid"] * len(z)))
    t_images, t_scene, t_z, t_valid = _blob_scenes(rng, 6, 30)
    ok = {}
    for sigma in (0.0, 0.4):
        res = []
        for i in range(6):
            bad = t_z[(t_scene == i) & ~t_valid][:4]
            path = model.edit(t_images[i], bad, "avoid", sigma=sigma)
            res += list(model.predict_proba(t_images[i], path[-1], "avoid") > 0.5)
        ok[sigma] = float(np.mean(res))
    assert ok[0.4] >= 0.9 and ok[0.4] > ok[0.0]
    a = model.edit(t_images[0], t_z[:3], "avoid", steps=4, seed=1)
    np.testing.assert_array_equal(a, model.edit(t_images[0], t_z[:3], "avoid", steps=4, seed=1))  # fixed draws
    assert not np.allclose(a, model.edit(t_images[0], t_z[:3], "avoid", steps=4, sigma=0.0))
    far = model.edit(t_images[0], np.array([[0.95, 0.05], [0.05, 0.95]]), "avoid", steps=10, lr=0.2, clip=True)
    assert (far >= model.z_low - 1e-6).all() and (far <= model.z_high + 1e-6).all()
    with pytest.raises(InvalidInputError, match="sigma"):
        model.edit(t_images[0], t_z[:3], "avoid", sigma=-1.0)


def test_z_dropout_one_hides_z_image_and_old_checkpoints_load(tmp_path):
    rng = np.random.default_rng(6)
    images = _toy(rng, 3, 4)[0]
    cfg = SpecificationConfig(user_types=("left",), steps=3, z_dropout=1.0)
    model = SpecificationModel(cfg)
    zi = torch.randn(5, 15)
    zt, s = torch.zeros(5, 2), torch.ones(5, 1)
    maps = model.net.rows_of([torch.rand(5, 16, 50, 50), torch.rand(5, 8, 25, 25), torch.rand(5, 4, 13, 13)],
                             torch.arange(5))
    torch.testing.assert_close(model.net.logit(zi, zt, s, maps), model.net.logit(zi * 0 + 3, zt, s, maps))
    # a checkpoint written before conv-3 pooling became the default (no path_layers / z_dropout keys)
    old = SpecificationModel(SpecificationConfig(user_types=("left",), steps=3, path_layers=(2,)))
    old.save(tmp_path / "old")
    doc = json.loads((tmp_path / "old" / "config.json").read_text())
    del doc["path_layers"], doc["z_dropout"]
    (tmp_path / "old" / "config.json").write_text(json.dumps(doc))
    again = SpecificationModel.load(tmp_path / "old")
    z = rng.uniform(0.1, 0.9, size=(7, 2))
    np.testing.assert_allclose(again.predict_proba(images[0], z, "left"), old.predict_proba(images[0], z, "left"),
                               atol=1e-6)


def test_known_median_and_colour_jitter():
    rng = np.random.default_rng(7)
    x = torch.as_tensor(rng.uniform(0.2, 0.8, size=(2, 3, 100, 100)), dtype=torch.float32)
    net = SpecificationModel(SpecificationConfig()).net
    med = x.flatten(2).median(-1).values
    for a, b in zip(net.encode_maps(x), net.encode_maps(x, med)):
        torch.testing.assert_close(a, b)
    grey = torch.full((2, 3, 4, 4), 0.5)
    torch.testing.assert_close(colour_jitter(grey, torch.Generator().manual_seed(0), True, 0.0), grey)
    small = 0.5 + 0.1 * (x[:, :, :4, :4] - 0.5)  # no clipping: a rotation about grey keeps the distance to grey
    rot = colour_jitter(small, torch.Generator().manual_seed(0), True, 0.0)
    assert not torch.allclose(rot, small)
    torch.testing.assert_close((rot - rot.mean(1, keepdim=True)).norm(dim=1),
                               (small - small.mean(1, keepdim=True)).norm(dim=1), atol=1e-5, rtol=1e-4)
    torch.testing.assert_close(rot.mean(1), small.mean(1), atol=1e-6, rtol=1e-5)
    con = colour_jitter(x, torch.Generator().manual_seed(0), False, 0.5)
    assert ((con >= 0) & (con <= 1)).all()
    torch.testing.assert_close(con.flatten(2).median(-1).values, med)


def test_item_colour_jitter_recolours_each_item_and_keeps_the_table():
    from skillweave.specify.scenes import Scene as TableScene
    from skillweave.specify.scenes import Symbol, render

    scene = TableScene([Symbol("plate", 0.3, 0.6, 0.085), Symbol("glass", 0.7, 0.4, 0.042),
                        Symbol("cutlery", 0.5, 0.2, 0.09, 0.3)], texture_seed=3)
    x = torch.as_tensor(render(scene), dtype=torch.float32).permute(2, 0, 1)[None] / 255
    med = x.flatten(2).median(-1).values
    labels = item_labels(x, med)
    assert int(labels.max()) == 3  # one blob per item, none from the table's grain
    out = item_colour_jitter(x, labels, 0.5, torch.Generator().manual_seed(0), contrast=3.0)
    table = labels[0] == 0
    torch.testing.assert_close(out[0][:, table], x[0][:, table])
    gains = []
    for k in (1, 2, 3):
        m = labels[0] == k
        assert not torch.allclose(out[0][:, m], x[0][:, m])
        gains.append(out[0][:, m].mean(1) / x[0][:, m].mean(1))
    assert not torch.allclose(gains[0], gains[1], atol=0.05)  # each item has its own colour change
    assert ((out >= 0) & (out <= 1)).all()


def test_mirror_predict_is_the_mean_over_the_table_mirrors():
    rng = np.random.default_rng(3)
    images, scene, trajs, valid = _toy(rng, n_scenes=3, per_scene=6)
    cfg = SpecificationConfig(user_types=("left",), steps=5, seed=0)
    data = SpecificationData.from_trajectories(images, scene, trajs, valid, ["left"] * len(valid), cfg)
    model = SpecificationModel(cfg).fit(data)
    z = rng.uniform(0, 1, size=(7, 2))
    views = [(images[0], z), (images[0].transpose(1, 0, 2)[::-1, ::-1], z[:, ::-1]),
             (images[0].transpose(1, 0, 2), 1 - z[:, ::-1]), (images[0][::-1, ::-1], 1 - z)]
    expect = np.mean([model.predict_proba(np.ascontiguousarray(i), np.ascontiguousarray(zz), "left")
                      for i, zz in views], axis=0)
    model.cfg.mirror_predict = True
    np.testing.assert_allclose(model.predict_proba(images[0], z, "left"), expect, rtol=1e-5, atol=1e-6)
    other = SpecificationModel(SpecificationConfig(user_types=("left",), start=(0.1, 0.5), goal=(0.9, 0.5),
                                                   augment=False, mirror_predict=True))
    with pytest.raises(InvalidInputError, match="mirror_predict=True needs start and goal"):
        other.predict_proba(images[0], z, "left")


def test_per_type_heads_and_path_offsets(tmp_path):
    rng = np.random.default_rng(8)
    images, scene, trajs, valid = _toy(rng, n_scenes=4, per_scene=10)
    cfg = SpecificationConfig(user_types=("left", "any"), steps=60, seed=0, classifier_heads="per_type",
                              path_offsets=(0.0, 0.04))
    types = ["left"] * 20 + ["any"] * 20
    data = SpecificationData.from_trajectories(images, scene, trajs, valid, types, cfg)
    model = SpecificationModel(cfg).fit(data)
    net = model.net
    assert isinstance(net.classifier, torch.nn.ModuleList) and len(net.classifier) == 2
    x = torch.as_tensor(images[:1], dtype=torch.float32).permute(0, 3, 1, 2) / 255
    zi, _, maps = net.encode_maps(x)
    zt = torch.as_tensor(rng.uniform(-0.3, 0.3, size=(6, 2)), dtype=torch.float32)
    rows = net.rows_of(maps, torch.zeros(6, dtype=torch.long))
    feats = net.path_pool(rows, zt)
    c = sum((16, 8, 4)[layer - 1] for layer in cfg.path_layers)
    assert feats.shape == (6, 2 * 3 * c)  # (max, mean) × (path, offset 0, offset 0.04) × channels
    # offset 0: both parallel curves are the path itself, so their statistics equal the path's
    first = feats[:, : 2 * 8]
    torch.testing.assert_close(feats[:, 2 * 8: 4 * 8], first)
    one_hot = {t: net.logit(zi.expand(6, -1), zt, torch.eye(2)[[j] * 6], rows) for j, t in enumerate(("left", "any"))}
    blend = net.logit(zi.expand(6, -1), zt, torch.tensor([[0.25, 0.75]]).expand(6, -1), rows)
    torch.testing.assert_close(blend, 0.25 * one_hot["left"] + 0.75 * one_hot["any"])
    model.save(tmp_path / "m")
    again = SpecificationModel.load(tmp_path / "m")
    z = rng.uniform(0.1, 0.9, size=(9, 2))
    np.testing.assert_allclose(again.predict_proba(images[1], z, "left"), model.predict_proba(images[1], z, "left"),
                               atol=1e-6)
    with pytest.raises(InvalidInputError, match="classifier_heads"):
        SpecificationModel(SpecificationConfig(classifier_heads="one_per_user"))
    with pytest.raises(InvalidInputError, match="path_offsets"):
        SpecificationConfig(path_offsets=(-0.04,))
