"""Albumentations reference timing for `benches/augment.rs` (a comparison script,
never a test dependency).

Times HueSaturationValue (hue only) + GaussNoise (sigma 10 in 0-255 units) on the
PNG images the Rust benchmark saves, at the same sizes, single-threaded (OpenCV and
OpenMP pinned to one thread) and with one worker process per core. Prints the same
key=value lines as the Rust benchmark.

    python3 -m venv /work/venv-alb && /work/venv-alb/bin/pip install albumentations
    cargo bench -p garm-data --bench augment          # prints images_dir=...
    /work/venv-alb/bin/python crates/dataset/benches/alb_bench.py IMAGES_DIR
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import glob  # noqa: E402
import multiprocessing as mp  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import albumentations as A  # noqa: E402
import cv2  # noqa: E402

cv2.setNumThreads(1)

SIGMA = 10.0


def pipeline():
    return A.Compose(
        [
            # Hue only: hue_shift_limit in degrees-like OpenCV units, S and V untouched.
            A.HueSaturationValue(hue_shift_limit=20, sat_shift_limit=0, val_shift_limit=0, p=1.0),
            A.GaussNoise(std_range=(SIGMA / 255.0, SIGMA / 255.0), mean_range=(0.0, 0.0), p=1.0),
        ],
        seed=0,
    )


def load(folder):
    paths = sorted(glob.glob(os.path.join(folder, "*.png")))
    return [cv2.cvtColor(cv2.imread(p, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB) for p in paths]


_IMGS = None
_PIPE = None


def _init(folder):
    global _IMGS, _PIPE
    cv2.setNumThreads(1)
    _IMGS = load(folder)
    _PIPE = pipeline()


def _work(i):
    out = _PIPE(image=_IMGS[i % len(_IMGS)])["image"]
    return int(out[0, 0, 0])


def best(rounds, f):
    t = float("inf")
    for _ in range(rounds):
        s = time.perf_counter()
        f()
        t = min(t, time.perf_counter() - s)
    return t


def main():
    root = sys.argv[1]
    n_by_size = {"224": int(sys.argv[2]) if len(sys.argv) > 2 else 400,
                 "1280x1024": int(sys.argv[3]) if len(sys.argv) > 3 else 24}
    rounds = 3
    cores = os.cpu_count() or 1
    print(f"albumentations={A.__version__} opencv={cv2.__version__} cores={cores}")
    for size, n in n_by_size.items():
        folder = os.path.join(root, size)
        _init(folder)
        for i in range(min(n, 8)):  # warm-up
            _work(i)
        t1 = best(rounds, lambda: [_work(i) for i in range(n)])
        mpix = _IMGS[0].shape[0] * _IMGS[0].shape[1] / 1e6
        print(f"size={size} images={n} threads=1 images_per_sec={n / t1:.1f} mpix_per_sec={n * mpix / t1:.1f}")
        with mp.Pool(cores, initializer=_init, initargs=(folder,)) as pool:
            pool.map(_work, range(cores * 2))  # warm-up
            tn = best(rounds, lambda: pool.map(_work, range(n), chunksize=max(1, n // (cores * 8))))
        print(f"size={size} images={n} threads={cores} images_per_sec={n / tn:.1f} mpix_per_sec={n * mpix / tn:.1f}")
        # Components, single thread.
        hsv = A.HueSaturationValue(hue_shift_limit=20, sat_shift_limit=0, val_shift_limit=0, p=1.0)
        noise = A.GaussNoise(std_range=(SIGMA / 255.0, SIGMA / 255.0), mean_range=(0.0, 0.0), p=1.0)
        th = best(rounds, lambda: [hsv(image=_IMGS[i % len(_IMGS)]) for i in range(n)])
        tg = best(rounds, lambda: [noise(image=_IMGS[i % len(_IMGS)]) for i in range(n)])
        print(f"size={size} threads=1 ms_per_image_noise={tg * 1e3 / n:.3f} ms_per_image_hue={th * 1e3 / n:.3f}")


if __name__ == "__main__":
    main()
