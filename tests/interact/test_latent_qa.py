"""LfII in a learned latent: dict observations, refitted maps, GP dynamics on the latent, node Q&A."""

from dataclasses import replace

import numpy as np
import pytest
import torch

from skillweave.interact.interventions import InterventionConfig, Strategy
from skillweave.interact.latent import LatentDynamics, LatentMapsConfig, LatentStateMaps, median_distance
from skillweave.interact.lfii import LfiiConfig, run_lfii, training_set
from skillweave.interact.nodes import NodeConfig
from skillweave.interact.policy import GPPolicyConfig
from skillweave.interact.qa import ColourPartExpert, ask_smallest_first
from skillweave.representation import ImageVAE, ImageVAEConfig
from skillweave.tasks.inspection import InspectionConfig, InspectionEnv, InspectionExpert

torch.set_num_threads(1)


def test_gp_latent_dynamics_predicts_a_linear_latent_motion():
    rng = np.random.default_rng(0)
    z = rng.normal(size=(300, 6))
    a = rng.uniform(-0.02, 0.02, size=(300, 3))
    shift = np.zeros((3, 6))
    shift[:, :3] = 10 * np.eye(3)
    z_next = z + a @ shift  # the action moves the first three latent axes
    dyn = LatentDynamics().fit(z, a, z_next, scale=median_distance(z, 400))
    zt, at = rng.normal(size=(20, 6)) * 0.3, rng.uniform(-0.02, 0.02, size=(20, 3))
    err = np.linalg.norm(dyn.predict(zt, at) - (zt + at @ shift), axis=1)
    still = np.linalg.norm(at @ shift, axis=1)  # the error of predicting "no change"
    assert err.mean() < 0.5 * still.mean()


def test_dict_observation_lfii_refits_the_latent_and_rebuilds_nodes():
    env = InspectionEnv(InspectionConfig(max_steps=14))
    layout = env._draw_layout(np.random.default_rng(0))

    class Fixed:  # one assembly for every demonstration, as the reproduction uses
        def __getattr__(self, name):
            return getattr(env, name)

        def reset(self, seed=None, options=None):
            return env.reset(seed=seed, options={"parts_xy": layout})

    vae = ImageVAE(ImageVAEConfig(widths=(4, 8, 16, 32), latent_dim=12, batch_size=16))
    maps = LatentStateMaps(vae, LatentMapsConfig(initial_epochs=1, finetune_frames=20, proprio_key="eef_pos"),
                           dynamics=LatentDynamics())
    step = env.config.max_step
    cfg = LfiiConfig(
        strategy=Strategy.CONDITIONAL_LFII, n_initial=2, n_demos=3, max_steps=14,
        intervention=InterventionConfig(window=3, threshold=1.0, magnitude=0.04, gain=0.3, max_action_norm=step),
        policy=GPPolicyConfig(lengthscale=0.5, signal_var=step**2, context_dims=1, max_action_norm=step),
        nodes=NodeConfig(stride=4),
    )
    res = run_lfii(Fixed(), InspectionExpert(), maps.state_maps(), cfg, np.random.default_rng(1))
    assert maps.n_refits == 2 and len(vae.history) == 2  # fit after demo 2, fine-tune after demo 3
    assert vae.history[1].n_images == 20  # the newest demonstration + replayed frames
    d = res.demos[2]
    assert set(d.observations) >= {"image", "eef_pos", "n_visited", "parts"}
    assert d.observations["image"].shape == (len(d) + 1, 64, 64, 3)
    assert d.intervened.any()  # threshold 1: the robot intervenes as soon as the window is full
    # nodes hold one latent point per demonstration, in the refitted latent
    assert res.nodes.n_demos == 3 and all(n.points.shape == (3, 12) for n in res.nodes.nodes)
    z0 = maps.node_state(res.demos[0].observations)
    first = res.nodes.nodes[0]
    assert np.min(np.linalg.norm(z0 - first.points[0], axis=1)) < 1e-9
    x, _ = training_set(res.demos, maps.state_maps())
    assert x.shape == (sum(len(e) for e in res.demos) - int(d.intervened.sum()), 16)  # latent, eef, n_visited
    np.testing.assert_allclose(x[:3, 12:15], res.demos[0].observations["eef_pos"][:3] / 0.1)
    assert res.policy.n_train == x.shape[0] and maps.dynamics is not None and maps.dynamics.fitted


def _painter(z: np.ndarray) -> np.ndarray:
    """A stand-in decoder: latent axis 0 picks what the centre of a 32 px image shows."""
    out = np.full((len(z), 32, 32, 3), 245, np.uint8)
    colours = {1: (215, 30, 25), 2: (40, 180, 50)}
    for i, v in enumerate(np.round(z[:, 0]).astype(int)):
        if v in colours:
            out[i, 8:24, 8:24] = colours[v]
    return out


def test_qa_asks_smallest_first_and_stops_once_every_part_is_recognised():
    # nodes: 0 big empty, 1 small red, 2 mid empty, 3 small green, 4 biggest red (never asked)
    centers = np.array([[0.0, 0], [1, 0], [0, 0], [2, 0], [1, 0]])
    radii = np.array([0.3, 0.01, 0.2, 0.02, 0.4])
    expert = ColourPartExpert(decode=_painter, part_colours={"red": (220, 30, 30), "green": (40, 180, 50)})
    res = ask_smallest_first(centers, radii, expert, 5, np.random.default_rng(0), done=expert.done)
    assert res.order.tolist() == [1, 3, 2, 0, 4]
    assert res.asked == [1, 3] and res.n_questions == 2 < len(radii)
    assert res.salient.tolist() == [False, True, False, True, False]
    assert expert.answers == {1: "red", 3: "green"} and expert.done()
    # without a stopping rule every node is asked; the empty views are not salient
    expert2 = ColourPartExpert(decode=_painter, part_colours={"red": (220, 30, 30), "green": (40, 180, 50)})
    all_asked = ask_smallest_first(centers, radii, expert2, 5, np.random.default_rng(0))
    assert all_asked.n_questions == 5 and all_asked.salient.tolist() == [False, True, False, True, True]


def test_qa_rejects_mismatched_nodes():
    expert = ColourPartExpert(decode=_painter, part_colours={"red": (220, 30, 30)})
    with pytest.raises(ValueError, match="one row per node"):
        ask_smallest_first(np.zeros((3, 2)), np.zeros(2), expert, 2, np.random.default_rng(0))
    with pytest.raises(ValueError, match="at least one part colour"):
        replace(expert, part_colours={})
