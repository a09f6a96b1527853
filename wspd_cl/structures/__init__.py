"""The trees the methods cluster lights with, each beside its numpy reference and its
device build: the BVH, the octree and its WSPD, the light tree (Lightcuts), the lit tree
(wspd-lit, wspd-tiles) and the pixel trees of image tiles."""
