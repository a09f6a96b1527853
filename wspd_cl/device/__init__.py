"""The OpenCL base: finding and probing devices, building the kernels once per context and build
variant (kernels/*.cl, headers in kernels/include/), the constants shared with them, the
kernels' include closure, and pyopencl's scans and sorts."""
