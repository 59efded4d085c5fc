"""The trial stage's figure: a configuration's picks before and after the lift."""

from collections.abc import Sequence

import matplotlib.pyplot as plt
from matplotlib.figure import Figure

from binpick.core.figures import note_figure


def lift_figure(
    panels: Sequence[tuple[str, str, object]], configuration: str, empty_note: str = "no pick poses to try"
) -> Figure:
    """Pick trials before and after the lift: one row per frame, for each choice (best, topmost) the
    snapshot before the cup comes and at the top of its lift (`binpick.trial.suction.LiftSnapshots`,
    or None where the mask had no pose), titled with the outcome; without panels, `empty_note`."""
    frames = list(dict.fromkeys(frame_id for frame_id, _, _ in panels))
    choices = list(dict.fromkeys(choice for _, choice, _ in panels))
    if not frames:
        return note_figure(empty_note, f"Pick trials of {configuration}")
    fig, axes = plt.subplots(
        len(frames), 2 * len(choices), figsize=(3.2 * 2 * len(choices), 2.6 * len(frames)), squeeze=False
    )
    for ax in axes.ravel():
        ax.set_axis_off()
    for frame_id, choice, shots in panels:
        row, column = frames.index(frame_id), 2 * choices.index(choice)
        for offset, (when, image) in enumerate(
            (
                ("before", None if shots is None else shots.before),
                ("after the lift", None if shots is None else shots.after),
            )
        ):
            ax = axes[row, column + offset]
            if image is None:
                ax.text(0.5, 0.5, "no pick pose", ha="center", va="center", transform=ax.transAxes)
            else:
                ax.imshow(image)
            outcome = "" if shots is None else f": {shots.outcome}"
            ax.set_title(f"{frame_id} {choice}, {when}{outcome if offset else ''}", fontsize=8)
    fig.suptitle(f"Pick trials of {configuration}: the mask's object green, another held object red", fontsize=10)
    fig.tight_layout()
    return fig
