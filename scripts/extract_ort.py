"""Take libonnxruntime.so out of the onnxruntime wheel that `make setup` downloaded from PyPI.

usage: extract_ort.py WHEEL_DIR OUT_DIR VERSION
"""
import glob
import sys
import zipfile

wheel_dir, out_dir, version = sys.argv[1:4]
wheels = glob.glob(f"{wheel_dir}/onnxruntime-{version}-*.whl")
if not wheels:
    sys.exit(f"no onnxruntime {version} wheel in {wheel_dir}")
name = f"onnxruntime/capi/libonnxruntime.so.{version}"
with zipfile.ZipFile(wheels[0]) as z:
    with z.open(name) as src, open(f"{out_dir}/libonnxruntime.so.{version}", "wb") as dst:
        dst.write(src.read())
print(f"extracted {name} to {out_dir}")
