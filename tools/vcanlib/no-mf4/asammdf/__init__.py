# Put first on PYTHONPATH in the vcan guest by tools/test: python-can imports its optional MF4
# support (asammdf) with every `import can`, which costs ~2 s there (slow system calls: 3.6 s →
# 1.4 s per process, measured 2026-12-13), and no vcan test reads or writes MF4. python-can
# treats this ImportError as "asammdf not installed".
raise ImportError("asammdf is left out in the vcan guest (tools/vcanlib/no-mf4)")
