//! Every option of the image-chain blocks (`software_camera`, `dot_tracker`, `optical_flow`)
//! changed and its effect checked on values (issue 17, docs/testing.md "Options coverage"):
//! against a reference written here from the module docs (a renderer of the fronto-parallel card,
//! hand-drawn dots with known centroids, analytic textures shifted by known amounts), or against a
//! second run that differs only in that option where the docs say how the two must differ. One
//! test binary (OpenCV makes each link slow).

mod common;

mod dot_tracker;
mod optical_flow;
mod optical_flow_crop;
mod software_camera;
