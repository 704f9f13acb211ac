"""Print what blur_map makes of one image in every dtype and layout (docs/inputs.md).

Run: python scripts/input_cases.py  (a markdown table, mean_blur per case or the error)
"""
import os
import tempfile
import warnings

import numpy as np

import blurlib
from blurlib.simulate.patterns import step_edge
img = step_edge(2.0, (128, 128), theta=0.3, seed=0)
ref = blurlib.mean_blur(img)
def run(x):
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            v = blurlib.mean_blur(x)
        return f"{v:.4f} px" + (" (= uint8, bit for bit)" if v == ref else "")
    except Exception as e:
        return f"{type(e).__name__}: {str(e)[:90]}"
cases = {
 "uint8": img,
 "np.array(img.tolist()) (int64)": np.array(img.tolist()),
 "int8 (img // 2: another image)": (img // 2).astype(np.int8),
 "int16 / int32 / uint32 / uint64": img.astype(np.int32),
 "big-endian >i8": img.astype(">i8"),
 "uint16 = img*257 (full scale)": img.astype(np.uint16) * 257,
 "uint16 = img (a dark 16-bit image)": img.astype(np.uint16),
 "float16 0..255": img.astype(np.float16),
 "float32 0..1": img.astype(np.float32) / 255,
 "float64 x 1e-20": img * 1e-20,
 "float64 x 1e300": img * 1e300,
 "big-endian >f8": img.astype(">f8"),
 "Fortran order": np.asfortranarray(img),
 "strided view": np.pad(img, 0)[::1, ::1][:, :],
 "int8 with -1": np.where(np.eye(128, dtype=bool), -1, img // 2).astype(np.int8),
 "int32 with 70000": np.where(np.eye(128, dtype=bool), 70000, img.astype(np.int32)),
 "float with NaN": np.where(np.eye(128, dtype=bool), np.nan, img.astype(float)),
 "bool": img > 100,
 "complex": img.astype(complex),
 "object (list with None)": np.array([[1, None]] * 64, dtype=object),
 "masked array": np.ma.masked_array(img, mask=img > 200),
}
big = np.zeros((256, 256), np.uint8); big[::2, ::2] = img
cases["strided view"] = big[::2, ::2]

fn = os.path.join(tempfile.mkdtemp(), "m.dat")
mm = np.memmap(fn, dtype=np.uint8, mode="w+", shape=img.shape); mm[:] = img; mm.flush()
cases["numpy.memmap"] = np.memmap(fn, dtype=np.uint8, mode="r", shape=img.shape)
for k, v in cases.items():
    print(f"| {k} | {run(v)} |")
