"""The paper's Fig. 1/2 for one joint: its samples with covariance ellipsoids, plus the per-joint
distance to the reference before and after the transfer.

The samples are those of a sample space (:mod:`motionstyle.spaces`): ``euler`` shows the
unwrapped Euler angles in the input's rotation order (the reference re-expressed in it, every
clip on the input's 360° branch); ``rotvec`` the rotation vectors about the reference's mean
rotation, which is what the default transfer matches, and is readable near gimbal lock.
"""

from __future__ import annotations

import os

import numpy as np

from ..errors import SkeletonError
from ..io import atomic_write
from ..motion import Motion
from ..options import DEFAULT_SPACE
from ..spaces import JointLayout, make_space

CLIPS = (("input", "#3478f6"), ("reference", "#e8413c"), ("output", "#2a9d55"))
_MIN_SPAN = 0.01  # degrees: the narrowest an axis of a projection is drawn


def plot_joint_stats(
    input_motion: Motion, reference: Motion, output: Motion, joint: str, path: str | os.PathLike[str],
    *, space: str = DEFAULT_SPACE, overwrite: bool = False,
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Write a PNG: the joint's samples in ``space`` (default: the transfer's) for the three
    clips as point clouds with 1σ and 2σ ellipses in three 2-D projections and ellipsoids in
    3-D, and a bar chart of every joint's distance to the reference before and after, the
    worst joints after the transfer labelled. Returns what the ellipses are drawn from: each
    clip's (mean (3,), covariance (3, 3)) in ``space``, keyed ``input``, ``reference``, ``output``.

    Raises
    ------
    SkeletonError
        If a clip lacks the joint.
    SettingsError
        For an unknown space.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..evaluate import evaluate

    samples = joint_samples((input_motion, reference, output), joint, space)
    gaussians = {name: (x.mean(axis=0), np.cov(x.T, ddof=0).reshape(3, 3)) for name, x in samples.items()}
    order = JointLayout.of(input_motion.skeleton, [joint]).orders[0]
    if make_space(space, (order,)).order_dependent:
        axes_names = [f"{axis} rotation (deg)" for axis in order]
        title = f"Euler angles ({order})"
    else:
        axes_names = [f"rotation vector {axis} (deg)" for axis in "xyz"]
        title = f"rotation vectors about the reference's mean ({space})"
    fig = plt.figure(figsize=(15, 9.5), dpi=100)
    grid = fig.add_gridspec(2, 3, height_ratios=[1, 1])
    for k, (a, b) in enumerate(((0, 1), (0, 2), (1, 2))):
        ax = fig.add_subplot(grid[0, k])
        for name, colour in CLIPS:
            x = samples[name]
            ax.scatter(x[:, a], x[:, b], s=6, alpha=0.35, color=colour, label=name)
            mean, cov = gaussians[name]
            for sigma, style in ((1, "-"), (2, "--")):
                ex, ey = _ellipse(mean[[a, b]], cov[np.ix_([a, b], [a, b])], sigma)
                ax.plot(ex, ey, style, color=colour, lw=1.6)
        ax.set_xlabel(axes_names[a])
        ax.set_ylabel(axes_names[b])
        ax.margins(0.08)  # axes follow the data: a joint that moves little along one axis is not squashed
        _at_least(ax, _MIN_SPAN)
        ax.grid(alpha=0.3)
        if k == 0:
            ax.legend(loc="best", fontsize=9)
    ax3 = fig.add_subplot(grid[1, 0], projection="3d")
    for name, colour in CLIPS:
        x = samples[name]
        ax3.scatter(x[:, 0], x[:, 1], x[:, 2], s=3, alpha=0.25, color=colour)
        ax3.plot_wireframe(*_ellipsoid(*gaussians[name]), color=colour, lw=0.5, alpha=0.6)
    ax3.set_xlabel(axes_names[0], fontsize=8)
    ax3.set_ylabel(axes_names[1], fontsize=8)
    ax3.set_zlabel(axes_names[2], fontsize=8)
    ax3.set_title("1σ ellipsoids", fontsize=10)
    bars = fig.add_subplot(grid[1, 1:])
    scores = evaluate(input_motion, reference, output)
    index = np.arange(len(scores.joints))
    bars.bar(index - 0.2, scores.style_distance_before, 0.4, color="#9aa0a6", label="input (before)")
    bars.bar(index + 0.2, scores.style_distance, 0.4, color=CLIPS[2][1], label="output (after)")
    bars.set_xticks(index, scores.joints, rotation=60, ha="right", fontsize=8)
    bars.set_ylabel("distance to reference (W2, deg)")
    tallest = np.maximum(scores.style_distance, scores.style_distance_before)
    top = float(tallest.max()) if tallest.size else 1.0
    worst = sorted(k for k in np.argsort(scores.style_distance)[::-1][:3] if scores.style_distance[k] >= 0.05)
    lifted = False
    for previous, k in zip([None, *worst], worst):  # the worst joints after the transfer, labelled above the bars
        lifted = previous is not None and previous >= k - 2 and not lifted  # a close neighbour's label: one higher
        value, clear = scores.style_distance[k], tallest[max(0, k - 1):k + 2].max()
        bars.annotate(f"{scores.joints[k]}\n{value:.1f}°", (index[k] + 0.2, value),
                      xytext=(index[k] + 0.2, clear + (0.04 + 0.13 * lifted) * top), ha="center", va="bottom",
                      fontsize=8, color=CLIPS[2][1], arrowprops={"arrowstyle": "-", "color": CLIPS[2][1], "lw": 0.8})
    bars.set_ylim(0, 1.3 * top)  # room for the labels
    bars.legend()
    bars.grid(axis="y", alpha=0.3)
    fig.suptitle(f"{joint}: {title} of input, reference and output, 1σ (solid) and 2σ (dashed)")
    fig.tight_layout()
    with atomic_write(path, overwrite=overwrite) as handle:
        fig.savefig(handle, format="png")
    plt.close(fig)
    return gaussians


def joint_samples(clips: tuple[Motion, Motion, Motion], joint: str, space: str) -> dict[str, np.ndarray]:
    """The joint's samples in ``space`` for (input, reference, output), keyed by clip name,
    each of shape (n_frames, 3): the space is fitted on the reference, Euler angles are in the
    input's rotation order and on the input's 360° branch.

    Examples
    --------
    In the ``rotvec`` space the reference is centred on its own mean rotation, and so is a
    fully transferred output:

    >>> import numpy as np
    >>> import motionstyle as ms
    >>> neutral, proud = ms.demo_clips()
    >>> styled = ms.StyleTransfer(timing="keep").fit(neutral, proud).transform(neutral)
    >>> samples = joint_samples((neutral, proud, styled), "LeftArm", "rotvec")
    >>> {name: x.shape for name, x in samples.items()}
    {'input': (120, 3), 'reference': (150, 3), 'output': (120, 3)}
    >>> [bool(np.abs(samples[name].mean(axis=0)).max() < 0.1) for name in ("reference", "output")]
    [True, True]
    """
    orders: tuple[str, ...] = ()
    layouts = {}
    for (name, _), motion in zip(CLIPS, clips):
        if joint not in motion.skeleton:
            raise SkeletonError(f"the {name} has no joint {joint!r}")
        layouts[name] = JointLayout.of(motion.skeleton, [joint])
        orders = orders or layouts[name].orders
    blocks = {name: layouts[name].angle_blocks(motion, orders) for (name, _), motion in zip(CLIPS, clips)}
    fitted = make_space(space, orders).fit([blocks["reference"]])
    samples = {name: np.concatenate([fitted.encode(b) for b in blocks[name]()])[:, 0] for name in blocks}
    if fitted.branch_ is not None:  # Euler: show every clip on the input's 360° branch
        for name in ("reference", "output"):
            turns = np.round((samples[name].mean(0) - samples["input"].mean(0)) / 360)
            samples[name] = samples[name] - 360 * turns
    return samples


def _at_least(ax, span: float) -> None:
    """Widen an axis whose data spans less than ``span`` degrees around its middle: a joint that
    does not turn about an axis shows a line, not magnified rounding noise."""
    for get, set_ in ((ax.get_xlim, ax.set_xlim), (ax.get_ylim, ax.set_ylim)):
        low, high = get()
        if high - low < span:
            middle = (low + high) / 2
            set_(middle - span / 2, middle + span / 2)


def _ellipse(mean: np.ndarray, cov: np.ndarray, sigma: float, n: int = 90) -> tuple[np.ndarray, np.ndarray]:
    values, vectors = np.linalg.eigh(cov)
    t = np.linspace(0, 2 * np.pi, n)
    circle = np.stack([np.cos(t), np.sin(t)])
    points = vectors @ (np.sqrt(np.clip(values, 0, None))[:, None] * sigma * circle)
    return mean[0] + points[0], mean[1] + points[1]


def _ellipsoid(mean: np.ndarray, cov: np.ndarray, n: int = 14):
    values, vectors = np.linalg.eigh(cov)
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0, np.pi, n // 2 + 1))
    sphere = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)])
    points = np.einsum("ab,bij->aij", vectors * np.sqrt(np.clip(values, 0, None)), sphere)
    return mean[0] + points[0], mean[1] + points[1], mean[2] + points[2]
