use std::path::PathBuf;

/// Where in a model source a problem is: the file (or another source name) and,
/// when it is known, the line of the offending element.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SourceLocation {
    pub source: PathBuf,
    pub line: Option<u32>,
}

impl std::fmt::Display for SourceLocation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.line {
            Some(l) => write!(f, "{}:{}", self.source.display(), l),
            None => write!(f, "{}", self.source.display()),
        }
    }
}

/// Everything that can go wrong while loading or querying a model.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("{path}: cannot read the model file: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{at}: malformed XML: {message}")]
    Xml { at: SourceLocation, message: String },
    #[error("{at}: invalid URDF: {message}")]
    Urdf { at: SourceLocation, message: String },
    #[error("{at}: joint `{joint}` names {role} link `{link}`, which the model does not have")]
    MissingLink {
        at: SourceLocation,
        joint: String,
        role: &'static str,
        link: String,
    },
    #[error("{at}: link `{link}` is the child of two joints (`{first}` and `{second}`): the kinematic graph is not a tree")]
    TwoParents {
        at: SourceLocation,
        link: String,
        first: String,
        second: String,
    },
    #[error("{at}: the kinematic graph has no root link (every link is some joint's child: there is a cycle through `{link}`)")]
    Cycle { at: SourceLocation, link: String },
    #[error("{at}: the model has several root links ({roots}); a floating-base model needs exactly one")]
    SeveralRoots { at: SourceLocation, roots: String },
    #[error("{at}: link `{link}` is not connected to the root link `{root}`")]
    Disconnected {
        at: SourceLocation,
        link: String,
        root: String,
    },
    #[error("{at}: joint `{joint}` has a zero or non-finite axis {axis:?}")]
    BadAxis {
        at: SourceLocation,
        joint: String,
        axis: [f64; 3],
    },
    #[error("{at}: joint `{joint}` has type `{kind}`, which wbc does not support (revolute, continuous, prismatic and fixed are)")]
    UnsupportedJoint {
        at: SourceLocation,
        joint: String,
        kind: String,
    },
    #[error("{at}: joint `{joint}`: {message}")]
    BadJoint {
        at: SourceLocation,
        joint: String,
        message: String,
    },
    #[error("{at}: link `{link}`: {message}")]
    BadInertia {
        at: SourceLocation,
        link: String,
        message: String,
    },
    #[error("the model has no joint named `{0}`")]
    UnknownJoint(String),
    #[error("the model has no frame named `{0}`")]
    UnknownFrame(String),
    #[error("{0}")]
    Invalid(String),
}
