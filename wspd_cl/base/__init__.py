"""What every layer uses: the user-error type, array conventions shared with the kernels,
the kernels' random numbers in numpy, the checked types of options, and the render settings."""
