//! Schema checking by field layout: parses `ros2msg` schema texts (a `.msg` text followed by
//! `MSG: pkg/Type` sections separated by lines of `=`) and compares the flattened field
//! layout — every leaf field's path and type, in order — with the layout of dovetail's
//! canonical text for the expected type. CDR is positional, so a tape is readable exactly when
//! the two layouts agree; comparing names only would accept a schema that decodes to garbage.
//!
//! Must not: decode messages, or accept a layout that differs in order, type or array shape.

use std::collections::BTreeMap;

use super::msg::MsgType;

/// Deepest nesting of message types accepted (guards against cyclic definitions).
const MAX_DEPTH: usize = 16;

/// How a field repeats.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Shape {
    Single,
    Fixed(usize),
    Sequence,
}

/// One field of a parsed message definition.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Field {
    name: String,
    /// A primitive (`float64`, `string`) or a resolved `pkg/Type`.
    base: String,
    shape: Shape,
}

/// A parsed `ros2msg` schema: the top-level fields and the nested definitions by `pkg/Type`.
#[derive(Debug, Clone)]
pub struct MsgDefinition {
    fields: Vec<Field>,
    nested: BTreeMap<String, Vec<Field>>,
}

const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
    "uint64", "string", "wstring",
];

/// `pkg/msg/Type` and `pkg/Type` both become `pkg/Type`.
pub fn normalize_type_name(name: &str) -> String {
    let parts: Vec<&str> = name.split('/').collect();
    match parts.as_slice() {
        [pkg, "msg", ty] => format!("{pkg}/{ty}"),
        _ => name.to_string(),
    }
}

fn package_of(type_name: &str) -> &str {
    type_name.split('/').next().unwrap_or("")
}

fn is_separator(line: &str) -> bool {
    let t = line.trim();
    t.len() >= 3 && t.bytes().all(|b| b == b'=')
}

/// Parses one field line; `Ok(None)` for blank lines, comments and constants.
fn parse_field(line: &str, package: &str) -> Result<Option<Field>, String> {
    let line = line.split('#').next().unwrap_or("").trim();
    if line.is_empty() {
        return Ok(None);
    }
    let (ty, rest) = line.split_once(char::is_whitespace).ok_or_else(|| format!("line `{line}` has no field name"))?;
    let rest = rest.trim();
    if rest.contains('=') {
        return Ok(None); // a constant: `int8 STATUS_FIX = 0`
    }
    let name = rest.split_whitespace().next().unwrap_or("").to_string();
    let (base, shape) = match ty.split_once('[') {
        None => (ty, Shape::Single),
        Some((base, dims)) => {
            let dims = dims.strip_suffix(']').ok_or_else(|| format!("bad array type `{ty}`"))?;
            let shape = if dims.is_empty() || dims.starts_with("<=") {
                Shape::Sequence
            } else {
                Shape::Fixed(dims.parse().map_err(|_| format!("bad array length in `{ty}`"))?)
            };
            (base, shape)
        }
    };
    let base = base.split("<=").next().unwrap_or(base); // bounded strings: string<=10
    let base = match base {
        "byte" | "char" => "uint8".to_string(),
        b if PRIMITIVES.contains(&b) => b.to_string(),
        "Header" => "std_msgs/Header".to_string(),
        b if b.contains('/') => normalize_type_name(b),
        b => format!("{package}/{b}"),
    };
    Ok(Some(Field { name, base, shape }))
}

impl MsgDefinition {
    /// Parses the schema text of type `name` (`pkg/msg/Type` or `pkg/Type`).
    pub fn parse(name: &str, text: &str) -> Result<Self, String> {
        let name = normalize_type_name(name);
        let mut sections: Vec<(String, Vec<&str>)> = vec![(name.clone(), Vec::new())];
        let mut lines = text.lines().peekable();
        while let Some(line) = lines.next() {
            if is_separator(line) {
                let header = lines.next().unwrap_or("").trim();
                let ty =
                    header.strip_prefix("MSG:").ok_or_else(|| format!("expected `MSG: pkg/Type`, found `{header}`"))?;
                sections.push((normalize_type_name(ty.trim()), Vec::new()));
            } else if let Some((_, body)) = sections.last_mut() {
                body.push(line);
            }
        }
        let mut fields = Vec::new();
        let mut nested = BTreeMap::new();
        for (i, (ty, body)) in sections.iter().enumerate() {
            let package = package_of(ty);
            let mut parsed = Vec::new();
            for line in body {
                if let Some(f) = parse_field(line, package)? {
                    parsed.push(f);
                }
            }
            if i == 0 {
                fields = parsed;
            } else {
                nested.insert(ty.clone(), parsed);
            }
        }
        Ok(MsgDefinition { fields, nested })
    }

    /// Every leaf field in CDR order as (`a.b.c`, `type` with array suffix).
    pub fn layout(&self) -> Result<Vec<(String, String)>, String> {
        let mut out = Vec::new();
        self.flatten(&self.fields, "", 0, &mut out)?;
        Ok(out)
    }

    fn flatten(
        &self,
        fields: &[Field],
        prefix: &str,
        depth: usize,
        out: &mut Vec<(String, String)>,
    ) -> Result<(), String> {
        if depth > MAX_DEPTH {
            return Err(format!("types nest deeper than {MAX_DEPTH} levels (a cyclic definition?)"));
        }
        for f in fields {
            let path = format!("{prefix}{}", f.name);
            let suffix = match f.shape {
                Shape::Single => String::new(),
                Shape::Fixed(n) => format!("[{n}]"),
                Shape::Sequence => "[]".to_string(),
            };
            if PRIMITIVES.contains(&f.base.as_str()) || f.base == "uint8" {
                out.push((path, format!("{}{suffix}", f.base)));
                continue;
            }
            let sub =
                self.nested.get(&f.base).ok_or_else(|| format!("type {} of field `{path}` is not defined", f.base))?;
            if f.shape != Shape::Single {
                out.push((path.clone(), format!("{}{suffix}", f.base)));
            }
            self.flatten(sub, &format!("{path}{suffix}."), depth + 1, out)?;
        }
        Ok(())
    }
}

/// Checks that a channel's schema (`name`, `text`) has the field layout of `expected`.
/// Returns a one-line description of the first difference.
pub fn check_layout(expected: MsgType, name: &str, text: &str) -> Result<(), String> {
    let canonical = MsgDefinition::parse(expected.schema_name(), &expected.schema_text())
        .and_then(|d| d.layout())
        .map_err(|e| format!("dovetail's own schema for {} does not parse: {e}", expected.schema_name()))?;
    let found = MsgDefinition::parse(name, text).and_then(|d| d.layout())?;
    for (i, (path, ty)) in canonical.iter().enumerate() {
        match found.get(i) {
            None => return Err(format!("field `{path}` ({ty}) is missing")),
            Some((p, t)) if p != path => {
                return Err(match found.iter().find(|(q, _)| q == path) {
                    None => format!("field `{path}` ({ty}) is missing (found `{p}` in its place)"),
                    Some(_) => format!("field `{p}` comes where `{path}` ({ty}) is expected"),
                });
            }
            Some((_, t)) if t != ty => return Err(format!("field `{path}` is {t}, expected {ty}")),
            Some(_) => {}
        }
    }
    if let Some((p, t)) = found.get(canonical.len()) {
        return Err(format!("unexpected extra field `{p}` ({t})"));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const ALL: [MsgType; 4] = [MsgType::Imu, MsgType::NavSatFix, MsgType::TwistStamped, MsgType::Image];

    #[test]
    fn canonical_texts_match_themselves() {
        for t in ALL {
            check_layout(t, t.schema_name(), &t.schema_text()).unwrap();
        }
    }

    #[test]
    fn imu_layout_is_flattened_in_cdr_order() {
        let d = MsgDefinition::parse("sensor_msgs/msg/Imu", &MsgType::Imu.schema_text()).unwrap();
        let layout = d.layout().unwrap();
        assert_eq!(layout[0], ("header.stamp.sec".to_string(), "int32".to_string()));
        assert_eq!(layout[2], ("header.frame_id".to_string(), "string".to_string()));
        assert_eq!(layout[6], ("orientation.w".to_string(), "float64".to_string()));
        assert_eq!(layout[7], ("orientation_covariance".to_string(), "float64[9]".to_string()));
        assert_eq!(layout.len(), 3 + 4 + 1 + 3 + 1 + 3 + 1);
    }

    #[test]
    fn a_missing_field_is_named() {
        let text = MsgType::Image.schema_text().replace("uint32 step\n", "");
        let err = check_layout(MsgType::Image, "sensor_msgs/msg/Image", &text).unwrap_err();
        assert!(err.contains("`step`"), "{err}");
    }

    #[test]
    fn a_changed_type_is_named() {
        let text = MsgType::NavSatFix.schema_text().replace("float64 altitude", "float32 altitude");
        let err = check_layout(MsgType::NavSatFix, "sensor_msgs/msg/NavSatFix", &text).unwrap_err();
        assert!(err.contains("altitude") && err.contains("float32"), "{err}");
    }

    #[test]
    fn another_type_with_the_same_name_is_refused() {
        let err = check_layout(MsgType::Imu, "sensor_msgs/msg/Imu", "float64 x\n").unwrap_err();
        assert!(err.contains("missing"), "{err}");
    }

    #[test]
    fn comments_constants_defaults_and_long_names_are_accepted() {
        let text = MsgType::TwistStamped
            .schema_text()
            .replace("Twist twist", "# velocity\ngeometry_msgs/msg/Twist twist  # the twist\nint32 A_CONSTANT=3");
        check_layout(MsgType::TwistStamped, "geometry_msgs/msg/TwistStamped", &text).unwrap();
    }

    #[test]
    fn undefined_nested_types_and_cycles_are_errors_not_panics() {
        assert!(check_layout(MsgType::Imu, "a/B", "a/C c\n").is_err());
        let cyclic =
            "a/B b\n================================================================================\nMSG: a/B\nB b\n";
        assert!(check_layout(MsgType::Imu, "a/B", cyclic).is_err());
    }
}
