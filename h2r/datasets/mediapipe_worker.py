"""Run MediaPipe Hands on frames; executed by the interpreter of the mediapipe environment.

Usage: ``python mediapipe_worker.py FRAMES.npy OUT.npz SIDE MIN_CONFIDENCE``. Imports only numpy and
mediapipe (never h2r). Writes ``uv`` (T, 21, 2) pixels (pixel centres at integers) and
``relative_m`` (T, 21, 3) world landmarks in metres (hand-centred, camera-aligned axes), NaN where
the requested hand is not found. The legacy solution labels handedness as if the image were
mirrored (a selfie camera), so for ordinary video the subject's right hand is labelled "Left".
"""

import sys

import numpy as np


def main(frames_path: str, out_path: str, side: str, min_confidence: float) -> None:
    import mediapipe as mp

    frames = np.load(frames_path, allow_pickle=False)  # (T, H, W, 3) uint8 RGB
    height, width = frames.shape[1:3]
    mirrored_label = {"right": "Left", "left": "Right"}[side]
    uv = np.full((len(frames), 21, 2), np.nan)
    relative_m = np.full((len(frames), 21, 3), np.nan)
    with mp.solutions.hands.Hands(static_image_mode=False, max_num_hands=2,
                                  min_detection_confidence=min_confidence,
                                  min_tracking_confidence=min_confidence) as hands:
        for t, frame in enumerate(frames):
            result = hands.process(np.ascontiguousarray(frame))
            candidates = [
                (handedness.classification[0].score, image, world)
                for handedness, image, world in zip(result.multi_handedness or [],
                                                    result.multi_hand_landmarks or [],
                                                    result.multi_hand_world_landmarks or [])
                if handedness.classification[0].label == mirrored_label]
            if candidates:
                _, image, world = max(candidates, key=lambda c: c[0])
                uv[t] = [(p.x * width - 0.5, p.y * height - 0.5) for p in image.landmark]
                relative_m[t] = [(p.x, p.y, p.z) for p in world.landmark]
    np.savez(out_path, uv=uv, relative_m=relative_m)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4]))
