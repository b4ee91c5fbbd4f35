//! Hand-built OpenAPI schemas for the wire types whose derived schema misleads generated clients.
//!
//! - [`Obstacle`]: a `oneOf` of four named components (`BoxObstacle`, ...) with a `discriminator`
//!   on `type` and `additionalProperties: false` (serde refuses unknown fields), so generators make
//!   one class per shape and name the right variant's field in errors.
//! - [`QuayCraneParams`]: built from [`QUAY_CRANE_FIELDS`], the table `check()` enforces: every
//!   field has its range, and its default is stated in the description, not as `default` (a
//!   request-only type: with `default`, generated clients send or require all fifteen fields).
//!
//! Fixed-length vectors carry `minItems` = `maxItems`, as serde refuses any other length. The unit
//! tests below check these schemas against serde's own view of the types.

use super::Obstacle;
use super::quay_crane::{QUAY_CRANE_FIELDS, QuayCraneParams};
use std::borrow::Cow;
use utoipa::openapi::RefOr;
use utoipa::openapi::schema::{
    AdditionalProperties, ArrayBuilder, Discriminator, KnownFormat, ObjectBuilder, OneOfBuilder,
    Ref, Schema, SchemaFormat, SchemaType, Type,
};
use utoipa::{PartialSchema, ToSchema};

fn number() -> ObjectBuilder {
    ObjectBuilder::new()
        .schema_type(Type::Number)
        .format(Some(SchemaFormat::KnownFormat(KnownFormat::Double)))
}

/// An array of exactly `n` numbers, described.
fn numbers(n: usize, description: &str, nullable: bool) -> RefOr<Schema> {
    let ty: SchemaType = if nullable {
        [Type::Array, Type::Null].into_iter().collect()
    } else {
        Type::Array.into()
    };
    ArrayBuilder::new()
        .schema_type(ty)
        .items(number())
        .min_items(Some(n))
        .max_items(Some(n))
        .description(Some(description))
        .into()
}

fn name_field() -> RefOr<Schema> {
    ObjectBuilder::new()
        .schema_type(
            [Type::String, Type::Null]
                .into_iter()
                .collect::<SchemaType>(),
        )
        .description(Some("A name for people (shown in error messages)."))
        .into()
}

fn positive(description: &str) -> RefOr<Schema> {
    number()
        .exclusive_minimum(Some(0.0))
        .description(Some(description))
        .into()
}

/// One variant's object: `type` (a single value), the fields, closed to anything else.
fn variant(
    tag: &str,
    description: &str,
    fields: Vec<(&str, RefOr<Schema>, bool)>,
) -> RefOr<Schema> {
    let mut o = ObjectBuilder::new()
        .schema_type(Type::Object)
        .description(Some(description))
        .property(
            "type",
            ObjectBuilder::new()
                .schema_type(Type::String)
                .enum_values(Some([tag])),
        )
        .required("type")
        .additional_properties(Some(AdditionalProperties::<Schema>::FreeForm(false)));
    for (name, schema, required) in fields {
        o = o.property(name, schema);
        if required {
            o = o.required(name);
        }
    }
    o.into()
}

/// The four shapes: (tag, component name, schema).
fn obstacle_variants() -> Vec<(&'static str, &'static str, RefOr<Schema>)> {
    vec![
        (
            "box",
            "BoxObstacle",
            variant(
                "box",
                "An oriented box. Rotation: `yaw_deg` about +z, or a unit quaternion `[x, y, z, w]`; not both.",
                vec![
                    ("name", name_field(), false),
                    ("center", numbers(3, "Centre [x, y, z] in metres.", false), true),
                    (
                        "half_extents",
                        numbers(3, "Half sizes along the box's own x, y, z, in metres (each > 0).", false),
                        true,
                    ),
                    (
                        "yaw_deg",
                        ObjectBuilder::new()
                            .schema_type([Type::Number, Type::Null].into_iter().collect::<SchemaType>())
                            .format(Some(SchemaFormat::KnownFormat(KnownFormat::Double)))
                            .description(Some("Rotation about +z in degrees."))
                            .into(),
                        false,
                    ),
                    (
                        "quaternion",
                        numbers(4, "A unit quaternion [x, y, z, w] (norm 1 within 1e-6).", true),
                        false,
                    ),
                ],
            ),
        ),
        (
            "cylinder",
            "CylinderObstacle",
            variant(
                "cylinder",
                "A right circular cylinder from `base_center` along `axis` (any length, normalised) for `height`.",
                vec![
                    ("name", name_field(), false),
                    ("base_center", numbers(3, "Centre of the base disc [x, y, z] in metres.", false), true),
                    ("axis", numbers(3, "Direction of the axis (not the zero vector).", false), true),
                    ("radius", positive("Radius in metres (> 0)."), true),
                    ("height", positive("Length along the axis in metres (> 0)."), true),
                ],
            ),
        ),
        (
            "capsule",
            "CapsuleObstacle",
            variant(
                "capsule",
                "All points within `radius` of the segment `a`-`b` (stays, cables, struts).",
                vec![
                    ("name", name_field(), false),
                    ("a", numbers(3, "One end of the segment [x, y, z] in metres.", false), true),
                    ("b", numbers(3, "The other end [x, y, z] in metres.", false), true),
                    ("radius", positive("Radius in metres (> 0)."), true),
                ],
            ),
        ),
        (
            "mesh",
            "MeshObstacle",
            variant(
                "mesh",
                "A triangle mesh (closed or not); triangles index into `vertices`.",
                vec![
                    ("name", name_field(), false),
                    (
                        "vertices",
                        ArrayBuilder::new()
                            .items(ArrayBuilder::new().items(number()).min_items(Some(3)).max_items(Some(3)))
                            .min_items(Some(1))
                            .description(Some("Vertices [x, y, z] in metres."))
                            .into(),
                        true,
                    ),
                    (
                        "triangles",
                        ArrayBuilder::new()
                            .items(
                                ArrayBuilder::new()
                                    .items(
                                        ObjectBuilder::new()
                                            .schema_type(Type::Integer)
                                            .format(Some(SchemaFormat::KnownFormat(KnownFormat::Int32)))
                                            .minimum(Some(0))
                                            .maximum(Some(u32::MAX)),
                                    )
                                    .min_items(Some(3))
                                    .max_items(Some(3)),
                            )
                            .min_items(Some(1))
                            .description(Some(
                                "Triangles as three indices into `vertices` (each less than its length).",
                            ))
                            .into(),
                        true,
                    ),
                ],
            ),
        ),
    ]
}

impl PartialSchema for Obstacle {
    fn schema() -> RefOr<Schema> {
        let mut d = Discriminator::new("type");
        let mut one = OneOfBuilder::new().description(Some(
            "A solid obstacle: one of four shapes, told apart by `type`.",
        ));
        for (tag, name, _) in obstacle_variants() {
            d.mapping
                .insert(tag.to_string(), format!("#/components/schemas/{name}"));
            one = one.item(Ref::from_schema_name(name));
        }
        one.discriminator(Some(d)).into()
    }
}

impl ToSchema for Obstacle {
    fn name() -> Cow<'static, str> {
        Cow::Borrowed("Obstacle")
    }
    fn schemas(schemas: &mut Vec<(String, RefOr<Schema>)>) {
        for (_, name, s) in obstacle_variants() {
            schemas.push((name.to_string(), s));
        }
    }
}

impl PartialSchema for QuayCraneParams {
    fn schema() -> RefOr<Schema> {
        let defaults = QuayCraneParams::default().values();
        let mut o = ObjectBuilder::new()
            .schema_type(Type::Object)
            .description(Some(
                "The parameters of one ship-to-shore quay crane; every length in metres and every \
                 field optional (its default is in its description). Besides each field's range, \
                 the crane must be buildable: width_m >= 4 member_m; rail_gauge_m >= 4 member_m + \
                 8; sill_height_m + 6 below boom_height_m - girder_depth_m / 2; apex_height_m at \
                 least 10 above boom_height_m + girder_depth_m / 2; the trolley (8 m) between the \
                 legs (member_m + 4 <= trolley_offset_m <= rail_gauge_m - member_m - 4); \
                 standoff_m > safety_margin_m. A violation is a 422 naming the field.",
            ))
            .additional_properties(Some(AdditionalProperties::<Schema>::FreeForm(false)))
            .examples([serde_json::json!({
                "outreach_m": 50.0, "boom_height_m": 42.0, "apex_height_m": 62.0
            })]);
        for (f, d) in QUAY_CRANE_FIELDS.iter().zip(defaults) {
            o = o.property(
                f.name,
                number()
                    .minimum(Some(f.min))
                    .maximum(Some(f.max))
                    .description(Some(format!(
                        "{} In [{}, {}]; default {d}.",
                        f.description, f.min, f.max
                    ))),
            );
        }
        o.into()
    }
}

impl ToSchema for QuayCraneParams {
    fn name() -> Cow<'static, str> {
        Cow::Borrowed("QuayCraneParams")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::quay_crane::default_scene;
    use serde_json::Value;

    fn json(s: RefOr<Schema>) -> Value {
        serde_json::to_value(s).unwrap()
    }

    fn props(v: &Value) -> Vec<String> {
        let mut k: Vec<String> = v["properties"]
            .as_object()
            .unwrap()
            .keys()
            .cloned()
            .collect();
        k.sort();
        k
    }

    #[test]
    fn obstacle_variants_match_what_serde_writes_and_reads() {
        let box_ = Obstacle::Box {
            name: Some("b".into()),
            center: [0.0; 3],
            half_extents: [1.0; 3],
            yaw_deg: Some(0.0),
            quaternion: Some([0.0, 0.0, 0.0, 1.0]),
        };
        let samples = [
            box_,
            Obstacle::Cylinder {
                name: Some("c".into()),
                base_center: [0.0; 3],
                axis: [0.0, 0.0, 1.0],
                radius: 1.0,
                height: 2.0,
            },
            Obstacle::Capsule {
                name: Some("s".into()),
                a: [0.0; 3],
                b: [1.0; 3],
                radius: 0.5,
            },
            Obstacle::Mesh {
                name: Some("m".into()),
                vertices: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
                triangles: vec![[0, 1, 2]],
            },
        ];
        let variants = obstacle_variants();
        for (o, (tag, _, schema)) in samples.iter().zip(variants) {
            let wire = serde_json::to_value(o).unwrap();
            let schema = json(schema);
            assert_eq!(wire["type"], *tag);
            let mut keys: Vec<String> = wire.as_object().unwrap().keys().cloned().collect();
            keys.sort();
            assert_eq!(keys, props(&schema), "{tag}");
            assert_eq!(schema["additionalProperties"], false);
            // serde refuses what the schema closes: an unknown field of this variant.
            let mut extra = wire.clone();
            extra["colour"] = "red".into();
            assert!(serde_json::from_value::<Obstacle>(extra).is_err(), "{tag}");
            // Each required property is required by serde too.
            for r in schema["required"].as_array().unwrap() {
                let mut less = wire.clone();
                less.as_object_mut().unwrap().remove(r.as_str().unwrap());
                assert!(
                    serde_json::from_value::<Obstacle>(less).is_err(),
                    "{tag}.{r}"
                );
            }
            // The fixed-length vectors: one element more is refused.
            for (k, p) in schema["properties"].as_object().unwrap() {
                if let Some(n) = p["maxItems"].as_u64()
                    && p["minItems"].as_u64() == Some(n)
                {
                    let mut longer = wire.clone();
                    longer[k].as_array_mut().unwrap().push(0.0.into());
                    assert!(
                        serde_json::from_value::<Obstacle>(longer).is_err(),
                        "{tag}.{k}"
                    );
                }
            }
        }
        let top = json(Obstacle::schema());
        assert_eq!(top["discriminator"]["propertyName"], "type");
        assert_eq!(top["oneOf"].as_array().unwrap().len(), 4);
    }

    #[test]
    fn quay_crane_schema_is_the_check_table() {
        let s = json(QuayCraneParams::schema());
        let wire = serde_json::to_value(QuayCraneParams::default()).unwrap();
        let mut keys: Vec<String> = wire.as_object().unwrap().keys().cloned().collect();
        keys.sort();
        assert_eq!(keys, props(&s));
        for f in &QUAY_CRANE_FIELDS {
            let p = &s["properties"][f.name];
            assert!(p.get("default").is_none(), "{}", f.name);
            assert_eq!(p["minimum"].as_f64(), Some(f.min));
            assert_eq!(p["maximum"].as_f64(), Some(f.max));
            let d = wire[f.name].as_f64().unwrap();
            assert!(
                d >= f.min && d <= f.max,
                "the default of {} is out of range",
                f.name
            );
        }
        assert!(QuayCraneParams::default().check().is_ok());
        assert!(default_scene().obstacles.len() > 10);
    }
}
