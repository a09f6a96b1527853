"""The OpenCL base: finding and probing devices, building the kernels once per context
(kernels/*.cl, headers in kernels/include/), the constants shared with them, the scene's buffers
on a device and batch ray queries against them."""
