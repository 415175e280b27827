"""The marked person's look, so that an answer of the model lying on someone else (a person
passing in front) is told apart from the marked person and refused.

    look = Look(region_colours(image, xy))   frame one: image (H, W, 3) uint8 BGR, markers xy (16, 2)
    look.distance(colours) -> float          a skeleton's region colours' distance from the look
    look.adapt(colours, distance)            a taken answer's colours folded into the reference
    look.relearn(colours)                    the person's look changed: the reference starts again

The look is the colour of five regions of the body: the trunk (inside the shoulders-hips
quadrilateral), the upper arms, the forearms, the thighs and the shins, each the median CIE L*a*b*
colour of points sampled on the region (left and right pooled, so the side labelling does not
matter). Two references are kept: frame one's, from the artist's markers (the markers choose the
person), and one adapted on the answers taken since (light and shading change as the body
turns). A region's difference from a reference is

    dE = sqrt((L_WEIGHT * dL)^2 + da^2 + db^2)

and a skeleton's distance is the lower of the trunk's dE and the median dE over the regions,
against the nearer of the two references. The adapted reference learns region by region, each
only from a colour near its own, so an answer taken on a shared shirt does not teach it someone
else's trousers. Someone else in front shows other colours on the trunk and on most limbs; the
marked person's own arm in front of the trunk changes the trunk alone, and a model's answer with
a limb or two off the body changes those limbs alone.
"""

import cv2
import numpy as np

from ...body import JOINT_INDEX

# lightness counts half as much as the colour (shading and the light change it most)
L_WEIGHT = 0.5
# the trunk region: the shoulders-hips quadrilateral shrunk to this share about its centre,
# sampled on a TRUNK_GRID x TRUNK_GRID grid
TRUNK_SHRINK = 0.7
TRUNK_GRID = 5
# each limb bone: points at these shares of its length, at these offsets (torso lengths) across it
ALONG = (0.25, 0.4, 0.55, 0.7)
ACROSS = (-0.05, 0.0, 0.05)
LIMB_REGIONS = (
    (("shoulder_l", "elbow_l"), ("shoulder_r", "elbow_r")),
    (("elbow_l", "wrist_l"), ("elbow_r", "wrist_r")),
    (("hip_l", "knee_l"), ("hip_r", "knee_r")),
    (("knee_l", "ankle_l"), ("knee_r", "ankle_r")),
)
# the adapted reference moves this share towards each taken answer whose distance is below
# ADAPT_BELOW (a doubtful answer does not teach the look)
ADAPT_RATE = 0.1
ADAPT_BELOW = 10.0

_NECK, _PELVIS = JOINT_INDEX["neck"], JOINT_INDEX["pelvis"]
_QUAD = [JOINT_INDEX[n] for n in ("shoulder_l", "shoulder_r", "hip_r", "hip_l")]
_LIMBS = [[(JOINT_INDEX[a], JOINT_INDEX[b]) for a, b in pairs] for pairs in LIMB_REGIONS]


def region_points(xy):
    """The sample points of each region for the joints xy (16, 2) px: a list of five (n_k, 2)
    float32 arrays (trunk, upper arms, forearms, thighs, shins)."""
    xy = np.asarray(xy, np.float64)
    torso = max(float(np.hypot(*(xy[_NECK] - xy[_PELVIS]))), 1.0)
    quad = xy[_QUAD]
    centre = quad.mean(axis=0)
    quad = centre + TRUNK_SHRINK * (quad - centre)
    u, v = (g.reshape(-1, 1) for g in np.meshgrid(np.linspace(0.0, 1.0, TRUNK_GRID),
                                                 np.linspace(0.0, 1.0, TRUNK_GRID)))
    # bilinear inside the quadrilateral: top edge shoulder_l -> shoulder_r, bottom hip_l -> hip_r
    top = (1.0 - u) * quad[0] + u * quad[1]
    bottom = (1.0 - u) * quad[3] + u * quad[2]
    regions = [((1.0 - v) * top + v * bottom).astype(np.float32)]
    along = np.array(ALONG).reshape(-1, 1, 1)
    across = np.array(ACROSS).reshape(1, -1, 1)
    for bones in _LIMBS:
        points = []
        for a, b in bones:
            d = xy[b] - xy[a]
            normal = np.array([-d[1], d[0]]) / max(float(np.hypot(*d)), 1e-6)
            points.append((xy[a] + along * d + across * torso * normal).reshape(-1, 2))
        regions.append(np.vstack(points).astype(np.float32))
    return regions


def region_colours(image, xy):
    """(5, 3) float32: each region's median L*a*b* colour (L in [0, 100]) in image (H, W, 3)
    uint8 BGR, for the joints xy (16, 2) px; points off the image read its edge."""
    regions = region_points(xy)
    points = np.vstack(regions).reshape(-1, 1, 2)
    bgr = cv2.remap(image, points[..., 0], points[..., 1], cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_REPLICATE)
    lab = cv2.cvtColor(bgr.astype(np.float32) / 255.0, cv2.COLOR_BGR2Lab).reshape(-1, 3)
    out, start = np.empty((len(regions), 3), np.float32), 0
    for k, r in enumerate(regions):
        out[k] = np.median(lab[start:start + len(r)], axis=0)
        start += len(r)
    return out


def region_distances(a, b):
    """(5,) dE of each region between two region colour arrays (5, 3):
    dE = sqrt((L_WEIGHT dL)^2 + da^2 + db^2)."""
    d = np.asarray(a, np.float64) - np.asarray(b, np.float64)
    return np.sqrt((L_WEIGHT * d[:, 0]) ** 2 + d[:, 1] ** 2 + d[:, 2] ** 2)


def colour_distance(a, b):
    """min(dE of the trunk, median dE over the regions) between two region colour arrays
    (5, 3), the trunk first."""
    de = region_distances(a, b)
    return float(min(de[0], np.median(de)))


class Look:
    """The marked person's look (module docstring), from frame one's ``region_colours`` of the
    markers (5, 3)."""

    def __init__(self, colours):
        self.first = np.asarray(colours, np.float32).copy()
        self.adapted = self.first.copy()

    def distance(self, colours):
        """The distance (dE, float >= 0) of a skeleton's ``region_colours`` (5, 3) from the
        look: the nearer of the two references."""
        return min(colour_distance(colours, self.first), colour_distance(colours, self.adapted))

    def relearn(self, colours):
        """The person's look has changed (``colours`` (5, 3) of an answer known to be theirs):
        the adapted reference starts again from it; frame one's is kept."""
        self.adapted = np.asarray(colours, np.float32).copy()

    def adapt(self, colours, distance):
        """Fold a taken answer's ``region_colours`` (5, 3), at its ``distance``, into the adapted
        reference, region by region: x_ref <- (1 - ADAPT_RATE) x_ref + ADAPT_RATE x where the
        distance and the region's own dE from the reference are both below ADAPT_BELOW (a new
        array: a copy of the run tracking backwards keeps its own)."""
        if distance < ADAPT_BELOW:
            colours = np.asarray(colours, np.float32)
            # each region learns only where its own colour lies within ADAPT_BELOW of the
            # reference: an answer taken on its trunk alone (someone else's limbs) or on its
            # limbs alone (someone else's trunk) must not teach the reference the other's colours
            rate = np.where(region_distances(colours, self.adapted) < ADAPT_BELOW,
                            ADAPT_RATE, 0.0)[:, None]
            self.adapted = (1.0 - rate) * self.adapted + rate * colours
