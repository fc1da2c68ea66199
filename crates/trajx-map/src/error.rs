//! Errors of the map crate.

use std::path::PathBuf;

/// What went wrong loading or using a map.
#[derive(Debug, thiserror::Error)]
pub enum MapError {
    /// The file could not be read.
    #[error("cannot read OpenDRIVE file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The text is not well-formed XML.
    #[error("not well-formed XML: {source}")]
    Xml {
        /// The XML error (it carries its own line and column).
        source: roxmltree::Error,
    },
    /// The root element is not `<OpenDRIVE>`.
    #[error("root element is <{found}>, expected <OpenDRIVE>")]
    NotOpenDrive {
        /// The root element's name.
        found: String,
    },
    /// An element that breaks the OpenDRIVE schema in a way the map cannot do without.
    #[error("{line}:{column}: <{element}>: {detail}")]
    Malformed {
        /// Line in the file, 1-based.
        line: u32,
        /// Column in the file, 1-based.
        column: u32,
        /// The element's name.
        element: String,
        /// What is wrong, with the offending value.
        detail: String,
    },
    /// Elements nest deeper than the parser accepts (a bound on the work and stack one file
    /// can demand).
    #[error("{line}:{column}: elements nest deeper than {limit} levels")]
    TooDeep {
        /// Line of the first element past the limit, 1-based.
        line: u32,
        /// Its column, 1-based.
        column: u32,
        /// The limit ([`crate::MAX_XML_DEPTH`]).
        limit: usize,
    },
    /// The file has more elements than the parser accepts.
    #[error("more than {limit} XML elements")]
    TooManyElements {
        /// The limit ([`crate::MAX_XML_ELEMENTS`]).
        limit: u64,
    },
    /// A road has no plan-view geometry.
    #[error("road {road_id} has no planView geometry")]
    EmptyPlanView {
        /// The road.
        road_id: String,
    },
    /// Rendering failed in the drawing backend.
    #[error("rendering to {path} failed: {detail}")]
    Render {
        /// The output file.
        path: PathBuf,
        /// The backend's message.
        detail: String,
    },
    /// A geodetic conversion failed (point outside what the projection covers).
    #[error("geodetic conversion failed: {source}")]
    Geodesy {
        /// The geodesy error.
        source: trajx_geometry::geodesy::GeodesyError,
    },
    /// The map has no usable `geoReference`.
    #[error("geoReference {proj:?} is not supported: {detail}")]
    GeoReference {
        /// The PROJ string (empty when absent).
        proj: String,
        /// What is missing or unsupported.
        detail: String,
    },
}
