//! The room file (`scenarios/room.toml`): rectangular walls and convex obstacles.
//!
//! ```toml
//! name = "hospital_room"
//! walls = { x_min = 0.0, x_max = 5.0, y_min = 0.0, y_max = 4.0 }   # metres, world frame
//!
//! [[obstacles]]
//! name = "bed"
//! rect = { x_min = 0.0, x_max = 2.1, y_min = 1.6, y_max = 2.6 }   # axis-aligned shorthand
//!
//! [[obstacles]]
//! name = "plant"
//! polygon = [[3.0, 3.0], [3.3, 3.0], [3.15, 3.3]]                  # convex, counter-clockwise
//! ```

use serde::Deserialize;

use crate::error::{ScenarioError, decode};
use caster_model::check_convex_ccw;

/// An axis-aligned rectangle x ∈ [x_min, x_max], y ∈ [y_min, y_max] in the world frame [m].
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rect {
    /// Smallest x [m].
    pub x_min: f64,
    /// Largest x [m].
    pub x_max: f64,
    /// Smallest y [m].
    pub y_min: f64,
    /// Largest y [m].
    pub y_max: f64,
}

impl Rect {
    /// The corners, counter-clockwise from (x_min, y_min).
    pub fn corners(&self) -> [[f64; 2]; 4] {
        [
            [self.x_min, self.y_min],
            [self.x_max, self.y_min],
            [self.x_max, self.y_max],
            [self.x_min, self.y_max],
        ]
    }

    /// Whether `p` lies in the closed rectangle.
    pub fn contains(&self, p: [f64; 2]) -> bool {
        (self.x_min..=self.x_max).contains(&p[0]) && (self.y_min..=self.y_max).contains(&p[1])
    }

    fn check(&self) -> Result<(), String> {
        let values = [self.x_min, self.x_max, self.y_min, self.y_max];
        if !values.iter().all(|v| v.is_finite()) {
            return Err(format!("{values:?} is not finite"));
        }
        if values.iter().any(|v| v.abs() > caster_model::MAX_COORDINATE) {
            return Err(format!(
                "{values:?} reaches more than {} m from the origin; coordinates are metres",
                caster_model::MAX_COORDINATE
            ));
        }
        if !(self.x_min < self.x_max && self.y_min < self.y_max) {
            return Err(format!(
                "x {}..{} and y {}..{} must both be non-empty (min < max)",
                self.x_min, self.x_max, self.y_min, self.y_max
            ));
        }
        Ok(())
    }
}

/// A named convex obstacle.
#[derive(Clone, Debug, PartialEq)]
pub struct Obstacle {
    /// Identifier, unique in the room, e.g. `bed`.
    pub name: String,
    /// Convex polygon in the world frame, counter-clockwise [m] (a `rect`
    /// shorthand is expanded to its four corners).
    pub polygon: Vec<[f64; 2]>,
}

/// The room: walls and the obstacles inside them.
#[derive(Clone, Debug, PartialEq)]
pub struct Room {
    /// Identifier of the room.
    pub name: String,
    /// The walls' inner faces; everything must stay inside.
    pub walls: Rect,
    /// Furniture that the object and the robot must avoid.
    pub obstacles: Vec<Obstacle>,
}

impl Room {
    /// The checks [`parse_room`] makes, for a room built in code: finite,
    /// non-empty walls, and every obstacle convex, counter-clockwise and
    /// inside them. The message names the obstacle by index and name.
    pub fn validate(&self) -> Result<(), String> {
        self.walls.check().map_err(|r| format!("walls: {r}"))?;
        for (i, o) in self.obstacles.iter().enumerate() {
            check_convex_ccw(&o.polygon).map_err(|e| format!("obstacles[{i}] `{}`: {}", o.name, e.reason))?;
            if let Some(p) = o.polygon.iter().find(|p| !self.walls.contains(**p)) {
                return Err(format!(
                    "obstacles[{i}] `{}` reaches ({}, {}), outside the walls",
                    o.name, p[0], p[1]
                ));
            }
        }
        Ok(())
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RoomFile {
    name: String,
    walls: Rect,
    #[serde(default)]
    obstacles: Vec<ObstacleFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ObstacleFile {
    name: String,
    rect: Option<Rect>,
    #[serde(default, deserialize_with = "caster_model::exact::option_arrays")]
    polygon: Option<Vec<[f64; 2]>>,
}

/// Parses the room and checks it: finite, non-empty walls; obstacles with
/// unique names, each given by exactly one of `rect` and `polygon`, convex,
/// counter-clockwise and inside the walls (touching them is fine).
pub fn parse_room(text: &str, origin: &str) -> Result<Room, ScenarioError> {
    let file: RoomFile = decode(text, origin)?;
    let invalid = |field: String, reason: String| ScenarioError::invalid(origin, field, reason);
    if let Some(problem) = caster_model::name_problem(&file.name) {
        return Err(invalid("name".into(), problem.into()));
    }
    file.walls.check().map_err(|r| invalid("walls".into(), r))?;
    let mut obstacles: Vec<Obstacle> = Vec::with_capacity(file.obstacles.len());
    for (i, raw) in file.obstacles.into_iter().enumerate() {
        let at = |key: &str| format!("obstacles[{i}].{key}");
        if let Some(problem) = caster_model::name_problem(&raw.name) {
            return Err(invalid(at("name"), problem.into()));
        }
        if let Some(j) = obstacles.iter().position(|o| o.name == raw.name) {
            return Err(invalid(
                at("name"),
                format!("`{}` is already the name of obstacles[{j}]", raw.name),
            ));
        }
        let (polygon, key) = match (raw.rect, raw.polygon) {
            (Some(rect), None) => {
                rect.check()
                    .map_err(|r| invalid(at("rect"), format!("obstacle `{}`: {r}", raw.name)))?;
                (rect.corners().to_vec(), "rect")
            }
            (None, Some(polygon)) => {
                check_convex_ccw(&polygon).map_err(|e| {
                    let field = e
                        .vertex
                        .map_or_else(|| at("polygon"), |v| format!("{}[{v}]", at("polygon")));
                    invalid(field, format!("obstacle `{}`: {}", raw.name, e.reason))
                })?;
                (polygon, "polygon")
            }
            _ => {
                return Err(invalid(
                    format!("obstacles[{i}]"),
                    format!("obstacle `{}` needs exactly one of `rect` and `polygon`", raw.name),
                ));
            }
        };
        if let Some(p) = polygon.iter().find(|p| !file.walls.contains(**p)) {
            return Err(invalid(
                at(key),
                format!(
                    "obstacle `{}` reaches ({}, {}), outside the walls",
                    raw.name, p[0], p[1]
                ),
            ));
        }
        obstacles.push(Obstacle {
            name: raw.name,
            polygon,
        });
    }
    Ok(Room {
        name: file.name,
        walls: file.walls,
        obstacles,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const WALLS: &str = "name = \"r\"\nwalls = { x_min = 0.0, x_max = 5.0, y_min = 0.0, y_max = 4.0 }\n";

    fn room(obstacles: &str) -> Result<Room, ScenarioError> {
        parse_room(&format!("{WALLS}{obstacles}"), "room.toml")
    }

    fn invalid_field(r: Result<Room, ScenarioError>) -> String {
        match r {
            Err(ScenarioError::Invalid { field, .. }) => field,
            other => panic!("expected an Invalid error, got {other:?}"),
        }
    }

    #[test]
    fn rect_and_polygon_obstacles() {
        let r = room(
            "[[obstacles]]\nname = \"bed\"\nrect = { x_min = 0.0, x_max = 2.1, y_min = 1.6, y_max = 2.6 }\n\
             [[obstacles]]\nname = \"plant\"\npolygon = [[3.0, 3.0], [3.3, 3.0], [3.15, 3.3]]\n",
        );
        let r = r.expect("valid room");
        assert_eq!(r.obstacles.len(), 2);
        assert_eq!(
            r.obstacles[0].polygon,
            vec![[0.0, 1.6], [2.1, 1.6], [2.1, 2.6], [0.0, 2.6]]
        );
    }

    #[test]
    fn empty_walls_rejected() {
        let r = parse_room(
            "name = \"r\"\nwalls = { x_min = 5.0, x_max = 5.0, y_min = 0.0, y_max = 4.0 }\n",
            "room.toml",
        );
        assert_eq!(invalid_field(r), "walls");
    }

    #[test]
    fn obstacle_outside_walls_rejected() {
        let r = room("[[obstacles]]\nname = \"bed\"\nrect = { x_min = 4.0, x_max = 5.5, y_min = 1.0, y_max = 2.0 }\n");
        assert_eq!(invalid_field(r), "obstacles[0].rect");
    }

    #[test]
    fn obstacle_clockwise_rejected() {
        let r = room("[[obstacles]]\nname = \"p\"\npolygon = [[3.0, 3.0], [3.15, 3.3], [3.3, 3.0]]\n");
        assert_eq!(invalid_field(r), "obstacles[0].polygon[1]");
    }

    #[test]
    fn obstacle_needs_one_shape() {
        let both = "[[obstacles]]\nname = \"p\"\npolygon = [[3.0, 3.0], [3.3, 3.0], [3.15, 3.3]]\n\
                    rect = { x_min = 1.0, x_max = 2.0, y_min = 1.0, y_max = 2.0 }\n";
        assert_eq!(invalid_field(room(both)), "obstacles[0]");
        assert_eq!(invalid_field(room("[[obstacles]]\nname = \"p\"\n")), "obstacles[0]");
    }

    #[test]
    fn duplicate_obstacle_names_rejected() {
        let r = room(
            "[[obstacles]]\nname = \"a\"\nrect = { x_min = 1.0, x_max = 2.0, y_min = 1.0, y_max = 2.0 }\n\
             [[obstacles]]\nname = \"a\"\nrect = { x_min = 3.0, x_max = 4.0, y_min = 1.0, y_max = 2.0 }\n",
        );
        assert_eq!(invalid_field(r), "obstacles[1].name");
        // `a ` beside `a` would be two obstacles that every message prints alike.
        // As TOML basic strings: a trailing or leading space, a newline, a right-to-left override.
        for name in [r#""a ""#, r#"" a""#, r#""a\nb""#, r#""bed\u202E""#] {
            let text = format!(
                "[[obstacles]]\nname = \"a\"\nrect = {{ x_min = 1.0, x_max = 2.0, y_min = 1.0, y_max = 2.0 }}\n\
                 [[obstacles]]\nname = {name}\nrect = {{ x_min = 3.0, x_max = 4.0, y_min = 1.0, y_max = 2.0 }}\n"
            );
            assert_eq!(invalid_field(room(&text)), "obstacles[1].name", "{name:?}");
        }
    }

    #[test]
    fn non_finite_rejected() {
        // TOML has `nan` and `inf` literals.
        let r = room("[[obstacles]]\nname = \"a\"\nrect = { x_min = 1.0, x_max = inf, y_min = 1.0, y_max = 2.0 }\n");
        assert_eq!(invalid_field(r), "obstacles[0].rect");
    }
}
