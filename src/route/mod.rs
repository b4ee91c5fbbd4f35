//! Where to fly: A* around blocked legs, then the paper's corner cutting. (Filled in by the route work.)
