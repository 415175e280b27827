"""A shin marked strongly foreshortened takes the opposite shin's frame-one appearance (beyond
the paper).

The tracker's frame-one template of a part is its block sampled over the marked anchor-to-tip
length and stretched to the block's rows, and the length prior's reference is that marked
length (``tracker.REFERENCE_LENGTH_WEIGHT``). A shin pointing at or away from the
camera on the marked frame (the knee bent in a stride) is marked a fraction of its length: its
template is then a stretched foot and the prior keeps the block short while the shin swings
back to its full image length a few frames later (docs/tracker.md, "Beyond the paper").

Clothing is left/right symmetric, so when one shin's marked length is under ``below`` x its
anatomical length (the rest-pose bone times the body's image scale, ``plan``) and the
opposite shin's is at least ``SIBLING_AT_LEAST`` x its own, the foreshortened shin takes:
- the opposite shin's frame-one template as its own frame-one and adapted template (the same
  block shape: both shins share their part's sizes; not mirrored: on the bench the mirrored
  block held a foreshortened shin less well);
- the opposite shin's marked length over anatomical length as its length prior's reference.
Forearms are left out: a forearm can stay pointing at the camera for many frames, and the
longer reference then pulls its block away from the hand (docs/history.md).
"""

SHINS = ("ankle_l", "ankle_r")
SIBLING_AT_LEAST = 0.8


def borrow_foreshortened_shins(parts, below):
    """Give each strongly foreshortened shin the opposite shin's frame-one appearance.

    parts: the tracker's part states on the marked frame (``tracker._PartState``: ``part.tip``,
    ``marked_length`` and ``length_px`` in pixels, ``model`` a ``morph_block.BlockModel``), changed
    in place; below: a shin counts as foreshortened when marked_length / length_px < below
    (0: never). Returns the tips of the shins that borrowed, a list of joint names.
    """
    by_tip = {state.part.tip: state for state in parts}
    ratio = {tip: by_tip[tip].marked_length / by_tip[tip].length_px for tip in SHINS}
    borrowed = [tip for tip, other in zip(SHINS, SHINS[::-1])
                if ratio[tip] < below and ratio[other] >= SIBLING_AT_LEAST]
    for tip in borrowed:
        state = by_tip[tip]
        other = by_tip[SHINS[1 - SHINS.index(tip)]]
        state.model.reset_adapted(other.model.first, first_share=1.0)
        state.marked_length = ratio[other.part.tip] * state.length_px
    return borrowed
