//! Validity of every object family: meshes closed, outward and of the expected genus; sizes
//! real; volumes matching closed forms; deterministic per seed.

use rand::RngExt;
use shapegrasp_geometry::math::Vec3;
use shapegrasp_geometry::rng;
use shapegrasp_geometry::topology;
use shapegrasp_objects::library::wall_min;
use shapegrasp_objects::{Category, MeshOptions, generate, object_seed, sample};

/// Genus of the closed surface a variant must have (handles and through-holes).
fn expected_genus(variant: &str) -> i64 {
    match variant {
        "mug" | "torus" | "funnel" | "pitcher" => 1,
        _ => 0,
    }
}

/// Checks the objects of `c` at `seeds`; returns the variants meshed.
fn check_category(c: Category, seeds: std::ops::Range<u64>) -> std::collections::BTreeSet<&'static str> {
    let opts = MeshOptions::default();
    let mut variants = std::collections::BTreeSet::new();
    for k in seeds {
        let seed = object_seed(42, k);
        let g = generate(c, seed, &opts).unwrap_or_else(|e| panic!("{c} seed {seed}: {e}"));
        let what = format!("{c}/{} seed {seed}", g.spec.variant);
        variants.insert(g.spec.variant);
        // The project's loader cleaning (duplicate vertices, zero-area faces) must find nothing.
        let mut cleaned = g.mesh.clone();
        let cr = shapegrasp_geometry::io::clean::clean(&mut cleaned);
        assert_eq!(cr, Default::default(), "{what}: cleaning on load would change the mesh");
        let r = topology::edge_report(&g.mesh);
        assert!(r.is_watertight(), "{what}: {r:?}");
        assert_eq!(topology::component_count(&g.mesh), 1, "{what}");
        // Euler characteristic of a closed surface: V - E + F = 2 - 2 genus, E = 3F / 2.
        let chi = g.mesh.vertices.len() as i64 - g.mesh.faces.len() as i64 / 2;
        assert_eq!(chi, 2 - 2 * expected_genus(g.spec.variant), "{what}: Euler characteristic");
        let b = g.mesh.aabb().unwrap();
        let ext = b.extent();
        assert!(ext.max_element() >= 0.02 && ext.max_element() <= 0.30, "{what}: size {ext:?}");
        assert!(ext.min_element() >= 0.005, "{what}: size {ext:?}");
        assert!(b.min.z.abs() < 1e-6 && b.center().truncate().length() < 1e-5, "{what}: placed {b:?}");
        assert!(g.mesh.faces.len() <= 8 * opts.target_triangles, "{what}: {} triangles", g.mesh.faces.len());
        let v = g.mesh.signed_volume();
        assert!(v > 0.0 && v < (ext.x * ext.y * ext.z) as f64, "{what}: volume {v}");
        if let Some(exact) = g.spec.exact_volume {
            assert!((v - exact).abs() < 0.02 * exact, "{what}: mesh volume {v} vs closed form {exact}");
        }
        // The decimated surface stays within about a voxel of the shape's zero set.
        let worst = g.mesh.vertices.iter().map(|&p| g.spec.sdf.eval(p - g.offset).abs()).fold(0.0, f32::max);
        assert!(
            worst < 2.0 * g.voxel + 0.003 * ext.max_element(),
            "{what}: vertex off the surface by {worst}"
        );
    }
    variants
}

macro_rules! family_tests {
    ($($name:ident => $cat:expr),* $(,)?) => {$(
        #[test]
        fn $name() {
            check_category($cat, 0..3);
        }
    )*};
}

family_tests! {
    box_family => Category::Box,
    can_family => Category::Can,
    bottle_family => Category::Bottle,
    bowl_family => Category::Bowl,
    mug_family => Category::Mug,
    cup_family => Category::Cup,
    plate_family => Category::Plate,
    ellipsoid_family => Category::Ellipsoid,
    cone_family => Category::Cone,
    torus_family => Category::Torus,
    banana_family => Category::Banana,
    tool_family => Category::Tool,
    superquadric_family => Category::Superquadric,
    vessel_family => Category::Vessel,
    fruit_family => Category::Fruit,
    slab_family => Category::Slab,
    lid_family => Category::Lid,
}

/// The families added on 2026-12-24 have several variants each: more seeds, so that every one
/// (pitcher with its handle, apple with its dimples, standing slabs) is meshed and checked.
#[test]
fn the_new_families_mesh_every_variant_closed() {
    let mut meshed = std::collections::BTreeSet::new();
    for c in [Category::Vessel, Category::Fruit, Category::Slab] {
        meshed.extend(check_category(c, 0..12));
    }
    let all = ["apple", "lemon", "pear", "pitcher", "slab", "stacking_cup", "strawberry"];
    assert_eq!(meshed, all.into_iter().collect(), "variants meshed and checked");
}

#[test]
fn parameters_stay_in_range_over_many_seeds() {
    let mut variants = std::collections::BTreeSet::new();
    for c in Category::ALL {
        for k in 0..300 {
            let s = sample(c, object_seed(7, k));
            variants.insert(s.variant);
            let b = s.sdf.bounds().unwrap();
            let ext = b.extent();
            let what = format!("{c}/{} #{k}: bounds {ext:?}", s.variant);
            // Conservative bounds (smooth unions are padded): the mesh tests check the exact box.
            assert!(ext.max_element() >= 0.02 && ext.max_element() <= 0.31, "{what}");
            assert!(
                s.min_feature >= 0.9 * wall_min(ext.max_element()).min(0.004),
                "{what}: {}",
                s.min_feature
            );
            assert!(s.exact_volume.is_none_or(|v| v > 0.0), "{what}");
            assert!(s.params.values().all(|v| v.is_finite()), "{what}");
            // The centre of the bounds region is not necessarily inside (rings, cups), but some
            // point of it is: the shape is not empty.
            let mut r = rng::seeded(k);
            let inside = (0..20_000).any(|_| {
                let p = b.min + Vec3::new(r.random(), r.random(), r.random()) * ext;
                s.sdf.eval(p) < 0.0
            });
            assert!(inside, "{what}: empty");
        }
    }
    for v in [
        "hammer",
        "spatula",
        "drill",
        "funnel",
        "cone",
        "sphere",
        "ellipsoid",
        "stacking_cup",
        "pitcher",
        "pear",
        "strawberry",
        "lemon",
        "apple",
        "slab",
        "lid",
    ] {
        assert!(variants.contains(v), "variant {v} never sampled");
    }
}

#[test]
fn deterministic_per_seed() {
    let opts = MeshOptions::default();
    let a = generate(Category::Mug, 5, &opts).unwrap();
    let b = generate(Category::Mug, 5, &opts).unwrap();
    assert_eq!(a.mesh, b.mesh);
    assert_eq!(a.spec.params, b.spec.params);
    let c = sample(Category::Mug, 6);
    assert_ne!(a.spec.params, c.params);
    // Object seeds of a run are distinct and depend on the run seed.
    let seeds: std::collections::HashSet<u64> = (0..1000).map(|i| object_seed(1, i)).collect();
    assert_eq!(seeds.len(), 1000);
    assert_ne!(object_seed(1, 0), object_seed(2, 0));
}

/// A box whose decimation lined vertices up into slivers that could not be split (found by `data
/// make --procedural 400 --seed 1`, object 52): a gentler decimation is used instead of failing.
#[test]
fn box_with_unsplittable_slivers_falls_back_to_a_gentler_decimation() {
    let seed = 13_348_871_268_624_874_192;
    let g = generate(Category::Box, seed, &MeshOptions::default()).expect("box 52 of the seed-1 library");
    let mut cleaned = g.mesh.clone();
    assert_eq!(shapegrasp_geometry::io::clean::clean(&mut cleaned), Default::default());
    assert!(topology::edge_report(&g.mesh).is_watertight());
    assert!(g.mesh.signed_volume() > 0.0);
}

/// A truncated cone (object 723 of `data make --procedural 1000 --seed 15`) whose decimation
/// pinched two sheets into an edge of four faces at every target and error, so it kept its
/// 195,204 marching-cubes triangles: the pinch's vertices are locked and the collapse redone.
#[test]
fn cone_whose_decimation_pinched_the_surface_is_decimated_closed() {
    let g = generate(Category::Cone, object_seed(15, 723), &MeshOptions::default()).unwrap();
    assert!(g.raw_triangles > 190_000, "{}", g.raw_triangles);
    assert!(g.mesh.faces.len() <= 4_100, "{} triangles", g.mesh.faces.len());
    assert!(topology::edge_report(&g.mesh).is_watertight());
    let p = &g.spec.params;
    let (r0, r1, h) = (p["base_radius"], p["top_radius"], p["height"]);
    let v = std::f64::consts::PI * h / 3.0 * (r0 * r0 + r0 * r1 + r1 * r1);
    assert!((g.mesh.signed_volume() - v).abs() < 0.01 * v, "{} vs {v}", g.mesh.signed_volume());
}
