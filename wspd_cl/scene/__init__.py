"""Scene files to arrays: the TOML format over mesh files (OBJ+MTL, PLY, glTF), materials and
surfaces (textures, shading normals, cut-outs, mirrors, glass), and why a render comes out black."""
