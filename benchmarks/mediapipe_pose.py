"""MediaPipe Pose on one clip; runs inside the benchmark's own venv (benchmarks/anchors_mediapipe.py).

    python mediapipe_pose.py CLIP OUT.json --cpu N [--stream]

CLIP: a movie or a folder of images (sorted by name). The legacy ``mp.solutions.pose`` solution
as BlendArMocap's users meet it, with the benchmark's settings: model_complexity=1, video mode
(static_image_mode=False), the default confidences (0.5 detection, 0.5 tracking), landmark
smoothing on. Every frame is fed in order from frame 1.
Writes {"image_size": [W, H], "frames": [1..N], "landmarks": [null or [[x, y, visibility] x 33],
...], "tracking_seconds", "cpu_seconds", "decode_seconds"}: x, y in the project's pixels (the
centre of the top-left pixel at (0, 0): MediaPipe's normalised x * W - 0.5), null where MediaPipe
found no person. Without --stream the clip is decoded into memory first and only the pose
solution is timed; with --stream frames are decoded as they are used (the whole pipeline, timed
from the outside by the caller).

This file imports only what the mediapipe venv has (mediapipe, its numpy and OpenCV): never core.
"""

import json
import os
import sys
import time


def _pin(cpu):
    os.sched_setaffinity(0, {cpu})
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "TF_NUM_INTEROP_THREADS",
                 "TF_NUM_INTRAOP_THREADS"):
        os.environ[name] = "1"


def _frames(clip):
    """Yield BGR images of a movie or an image folder, in order."""
    import cv2
    if os.path.isdir(clip):
        for name in sorted(os.listdir(clip)):
            image = cv2.imread(os.path.join(clip, name), cv2.IMREAD_COLOR)
            if image is not None:
                yield image
        return
    capture = cv2.VideoCapture(clip)
    try:
        while True:
            ok, image = capture.read()
            if not ok:
                return
            yield image
    finally:
        capture.release()


def main(argv):
    clip, out = argv[0], argv[1]
    cpu = int(argv[argv.index("--cpu") + 1])
    stream = "--stream" in argv
    _pin(cpu)
    import cv2
    cv2.setNumThreads(1)
    import mediapipe as mp

    start = time.perf_counter()
    images = _frames(clip) if stream else list(_frames(clip))
    decode_seconds = 0.0 if stream else time.perf_counter() - start
    landmarks, size = [], None
    start, start_cpu = time.perf_counter(), time.process_time()
    with mp.solutions.pose.Pose(static_image_mode=False, model_complexity=1) as pose:
        for image in images:
            h, w = image.shape[:2]
            size = (w, h)
            result = pose.process(cv2.cvtColor(image, cv2.COLOR_BGR2RGB))
            if result.pose_landmarks is None:
                landmarks.append(None)
                continue
            # MediaPipe's x, y are normalised to the image's edges: pixel = x W - 1/2
            landmarks.append([[p.x * w - 0.5, p.y * h - 0.5, p.visibility]
                              for p in result.pose_landmarks.landmark])
    seconds, cpu_seconds = time.perf_counter() - start, time.process_time() - start_cpu
    with open(out, "w", encoding="utf-8") as f:
        json.dump({"image_size": list(size or (0, 0)), "frames": list(range(1, len(landmarks) + 1)),
                   "landmarks": landmarks, "tracking_seconds": seconds, "cpu_seconds": cpu_seconds,
                   "decode_seconds": decode_seconds}, f)


if __name__ == "__main__":
    main(sys.argv[1:])
