//! The page, embedded in the binary (plain JavaScript modules, nothing fetched from
//! elsewhere).

/// `/`.
pub const INDEX_HTML: &str = include_str!("../web/index.html");
/// `/app.js`: the user interface, the WebSocket protocol and the clock.
pub const APP_JS: &str = include_str!("../web/app.js");
/// `/gl.js`: WebGL2 drawing (skinning and morphing in the vertex shader, `render`'s
/// camera and light).
pub const GL_JS: &str = include_str!("../web/gl.js");
/// `/style.css`.
pub const STYLE_CSS: &str = include_str!("../web/style.css");
