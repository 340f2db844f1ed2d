//! The marker dictionaries a rig may name.

/// An OpenCV predefined ArUco dictionary, named as in OpenCV
/// (`DICT_5X5_1000`, ...).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Dictionary {
    /// OpenCV's name, e.g. `DICT_4X4_250`.
    pub name: &'static str,
    /// OpenCV's `PREDEFINED_DICTIONARY_NAME` value.
    pub opencv_id: i32,
    /// Bits along one side of the marker's code (without the border).
    pub marker_bits: u32,
    /// How many markers the dictionary holds (valid ids are `0..size`).
    pub size: u32,
}

const DICTIONARIES: [Dictionary; 21] = [
    dict("DICT_4X4_50", 0, 4, 50),
    dict("DICT_4X4_100", 1, 4, 100),
    dict("DICT_4X4_250", 2, 4, 250),
    dict("DICT_4X4_1000", 3, 4, 1000),
    dict("DICT_5X5_50", 4, 5, 50),
    dict("DICT_5X5_100", 5, 5, 100),
    dict("DICT_5X5_250", 6, 5, 250),
    dict("DICT_5X5_1000", 7, 5, 1000),
    dict("DICT_6X6_50", 8, 6, 50),
    dict("DICT_6X6_100", 9, 6, 100),
    dict("DICT_6X6_250", 10, 6, 250),
    dict("DICT_6X6_1000", 11, 6, 1000),
    dict("DICT_7X7_50", 12, 7, 50),
    dict("DICT_7X7_100", 13, 7, 100),
    dict("DICT_7X7_250", 14, 7, 250),
    dict("DICT_7X7_1000", 15, 7, 1000),
    dict("DICT_ARUCO_ORIGINAL", 16, 5, 1024),
    dict("DICT_APRILTAG_16h5", 17, 4, 30),
    dict("DICT_APRILTAG_25h9", 18, 5, 35),
    dict("DICT_APRILTAG_36h10", 19, 6, 2320),
    dict("DICT_APRILTAG_36h11", 20, 6, 587),
];

const fn dict(name: &'static str, opencv_id: i32, marker_bits: u32, size: u32) -> Dictionary {
    Dictionary {
        name,
        opencv_id,
        marker_bits,
        size,
    }
}

impl Dictionary {
    /// Looks a dictionary up by its OpenCV name (exact spelling).
    pub fn from_name(name: &str) -> Option<Dictionary> {
        DICTIONARIES.iter().copied().find(|dict| dict.name == name)
    }

    /// Every dictionary name benchvision knows, for error messages.
    pub fn known_names() -> Vec<&'static str> {
        DICTIONARIES.iter().map(|dict| dict.name).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_dictionaries_by_opencv_name() {
        let dict = Dictionary::from_name("DICT_7X7_250").expect("known");
        assert_eq!((dict.opencv_id, dict.marker_bits, dict.size), (14, 7, 250));
        assert!(Dictionary::from_name("DICT_8X8_50").is_none());
    }
}
