"""Run MediaPipe Hands on frames; executed by the interpreter of the mediapipe environment.

Usage: ``python mediapipe_worker.py FRAMES.npy OUT.npz MIN_CONFIDENCE``. Imports only numpy and mediapipe (never
h2r). Writes, for each side of the subject (``right``, ``left``), ``uv_<side>`` (T, 21, 2) pixels (pixel centres
at integers) and ``relative_m_<side>`` (T, 21, 3) world landmarks in metres (hand-centred, camera-aligned axes),
NaN where that hand is not found. The legacy solution labels handedness as if the image were mirrored (a selfie
camera), so for ordinary video the subject's right hand is labelled "Left".
"""

import sys

import numpy as np

MIRRORED_LABEL = {"right": "Left", "left": "Right"}  # the subject's side -> MediaPipe's label


def main(frames_path: str, out_path: str, min_confidence: float) -> None:
    import mediapipe as mp

    frames = np.load(frames_path, allow_pickle=False)  # (T, H, W, 3) uint8 RGB
    height, width = frames.shape[1:3]
    out = {}
    for side in MIRRORED_LABEL:
        out[f"uv_{side}"] = np.full((len(frames), 21, 2), np.nan)
        out[f"relative_m_{side}"] = np.full((len(frames), 21, 3), np.nan)
    with mp.solutions.hands.Hands(static_image_mode=False, max_num_hands=2,
                                  min_detection_confidence=min_confidence,
                                  min_tracking_confidence=min_confidence) as hands:
        for t, frame in enumerate(frames):
            result = hands.process(np.ascontiguousarray(frame))
            found = list(zip(result.multi_handedness or [], result.multi_hand_landmarks or [],
                             result.multi_hand_world_landmarks or []))
            for side, label in MIRRORED_LABEL.items():
                candidates = [(h.classification[0].score, image, world) for h, image, world in found
                              if h.classification[0].label == label]
                if candidates:
                    _, image, world = max(candidates, key=lambda c: c[0])
                    out[f"uv_{side}"][t] = [(p.x * width - 0.5, p.y * height - 0.5) for p in image.landmark]
                    out[f"relative_m_{side}"][t] = [(p.x, p.y, p.z) for p in world.landmark]
    np.savez(out_path, **out)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], float(sys.argv[3]))
