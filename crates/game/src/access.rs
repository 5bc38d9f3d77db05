//! Who may play (issue 19, `PROTOCOL.md` "Who may connect"): the `Host` and `Origin`
//! allow-lists and the two per-server tokens that decide a connection's source kind.
//!
//! A recorded episode's source kind is data (DESIGN.md §6: never label generated data as
//! human), so the server decides it, not the client:
//!
//! * the **page token** is embedded in the page `GET /` serves; a connection presenting it
//!   must come from a browser (an `Origin` header) showing the page's own origin, and its
//!   episodes are recorded as `human`;
//! * the **operator-model token** is printed by `playsafe play` for `playsafe bot`; its
//!   episodes are recorded as `operator-model`.
//!
//! The `Host` check keeps DNS-rebinding pages out: a foreign page whose name resolves to this
//! machine is same-origin with itself, so it could read the page token; it cannot make its
//! browser send one of our host names. Both tokens are 128 bits from the operating system's
//! random source, compared in constant time.
//!
//! What this does not do: tell a person from a program that loads the page like a browser.
//! Recordings from a public playtest are as honest as its players.

use std::fmt;
use std::net::{IpAddr, SocketAddr};

use rand::RngCore;

use crate::protocol::PlayerKind;

/// A per-server secret: 128 random bits as 32 lowercase hex digits.
#[derive(Clone, PartialEq, Eq)]
pub struct Token(String);

impl Token {
    /// A fresh token from the operating system's random source.
    pub fn random() -> Self {
        let mut bytes = [0u8; 16];
        rand::rngs::OsRng.fill_bytes(&mut bytes);
        Self(bytes.iter().map(|b| format!("{b:02x}")).collect())
    }

    /// The token's text.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// Whether `given` is this token (constant time in the token's length).
    pub fn matches(&self, given: &str) -> bool {
        let (a, b) = (self.0.as_bytes(), given.as_bytes());
        a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
    }
}

impl fmt::Debug for Token {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("Token(…)")
    }
}

/// Why a request was refused (an HTTP 403 with this text as the body).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Refusal {
    /// The `Host` header is not one of this server's names.
    Host(String),
    /// The `Origin` header is not allowed.
    Origin(String),
    /// A page-token connection without an `Origin` header (browsers always send one).
    NoOrigin,
    /// No token, or neither token.
    Token,
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Refusal::Host(h) => write!(
                f,
                "Host {h:?} is not a name of this game server (a page on another site cannot play here)"
            ),
            Refusal::Origin(o) => write!(
                f,
                "Origin {o:?} is not allowed to play (only the game's own page; `playsafe play --allow-origin` adds one)"
            ),
            Refusal::NoOrigin => f.write_str(
                "the page's token is for browsers, which send an Origin header; the operator model uses its own token",
            ),
            Refusal::Token => f.write_str(
                "missing or wrong token: load the game page again (the server may have restarted), or give `playsafe bot` the operator-model URL that `playsafe play` printed",
            ),
        }
    }
}

/// The allow-lists and tokens of one server.
#[derive(Clone, Debug)]
pub struct Access {
    /// Allowed `Host` values, lowercase `host[:port]`.
    hosts: Vec<String>,
    /// Allowed `Origin` values, lowercase `scheme://host[:port]`.
    origins: Vec<String>,
    page: Token,
    bot: Token,
}

/// `ip:port` as a `Host` header writes it (IPv6 in brackets).
fn authority(ip: IpAddr, port: u16) -> String {
    match ip {
        IpAddr::V4(v4) => format!("{v4}:{port}"),
        IpAddr::V6(v6) => format!("[{v6}]:{port}"),
    }
}

/// Parses an `--allow-origin` value: `http://` or `https://`, a host, an optional port, no
/// path. Returns it lowercased, without a trailing slash.
pub fn parse_origin(text: &str) -> Result<String, String> {
    let t = text.trim().trim_end_matches('/').to_ascii_lowercase();
    let rest = t
        .strip_prefix("http://")
        .or_else(|| t.strip_prefix("https://"))
        .ok_or_else(|| format!("{text:?}: an origin starts with http:// or https://"))?;
    if rest.is_empty()
        || rest.contains(['/', '?', '#', '@', ' '])
        || !rest.is_ascii()
        || rest.chars().any(|c| c.is_ascii_control())
    {
        return Err(format!(
            "{text:?}: an origin is scheme://host[:port], without a path (e.g. https://play.example.org)"
        ));
    }
    Ok(t)
}

impl Access {
    /// The lists for a server listening on `listen` (its bound address, port included):
    /// the names a browser can reach it by — the bound address, and for a loopback or
    /// unspecified (`0.0.0.0`, `::`) bind `localhost`, `127.0.0.1` and `[::1]`; for an
    /// unspecified bind also each of `interfaces` (the machine's addresses) and `hostnames`
    /// — each with the port, plus the `extra` origins (parsed with [`parse_origin`]) and
    /// their hosts. Fresh random tokens.
    pub fn new(
        listen: SocketAddr,
        interfaces: &[IpAddr],
        hostnames: &[String],
        extra: &[String],
    ) -> Result<Self, String> {
        let port = listen.port();
        let ip = listen.ip();
        let mut hosts = vec![authority(ip, port)];
        if ip.is_loopback() || ip.is_unspecified() {
            hosts.push(format!("localhost:{port}"));
            hosts.push(format!("127.0.0.1:{port}"));
            hosts.push(format!("[::1]:{port}"));
        }
        if ip.is_unspecified() {
            hosts.extend(interfaces.iter().map(|a| authority(*a, port)));
            hosts.extend(
                hostnames
                    .iter()
                    .filter(|h| !h.is_empty())
                    .map(|h| format!("{}:{port}", h.to_ascii_lowercase())),
            );
        }
        if port == 80 {
            // Browsers leave the default port out of Host and Origin.
            let bare: Vec<String> = hosts
                .iter()
                .filter_map(|h| h.strip_suffix(":80").map(str::to_string))
                .collect();
            hosts.extend(bare);
        }
        let mut origins: Vec<String> = hosts.iter().map(|h| format!("http://{h}")).collect();
        for e in extra {
            let o = parse_origin(e)?;
            let auth = o
                .split_once("://")
                .map(|(_, a)| a.to_string())
                .unwrap_or_default();
            hosts.push(auth);
            origins.push(o);
        }
        hosts.sort();
        hosts.dedup();
        origins.sort();
        origins.dedup();
        Ok(Self {
            hosts,
            origins,
            page: Token::random(),
            bot: Token::random(),
        })
    }

    /// The token embedded in the page (connections presenting it are `human`).
    pub fn page_token(&self) -> &str {
        self.page.as_str()
    }

    /// The operator model's token (connections presenting it are `operator-model`).
    pub fn bot_token(&self) -> &str {
        self.bot.as_str()
    }

    /// The allowed `Host` values.
    pub fn hosts(&self) -> &[String] {
        &self.hosts
    }

    /// The allowed `Origin` values.
    pub fn origins(&self) -> &[String] {
        &self.origins
    }

    /// Whether `host` (the request's `Host` header) names this server. Checked for every
    /// request, the page included, so that the page token is never served to a foreign name.
    pub fn check_host(&self, host: Option<&str>) -> Result<(), Refusal> {
        let h = host.unwrap_or_default().trim().to_ascii_lowercase();
        // An extra origin's host may arrive with or without its default port.
        let bare = h
            .strip_suffix(":443")
            .or_else(|| h.strip_suffix(":80"))
            .unwrap_or(&h);
        if self.hosts.iter().any(|a| *a == h || a == bare) {
            Ok(())
        } else {
            Err(Refusal::Host(
                host.unwrap_or_default().chars().take(100).collect(),
            ))
        }
    }

    /// Admits a WebSocket connection: its `Host` names this server, its `Origin` (if any) is
    /// allowed, and its token decides the kind (the page token also needs an `Origin`).
    pub fn admit(
        &self,
        host: Option<&str>,
        origin: Option<&str>,
        token: Option<&str>,
    ) -> Result<PlayerKind, Refusal> {
        self.check_host(host)?;
        if let Some(o) = origin {
            let lower = o.trim().to_ascii_lowercase();
            if !self.origins.contains(&lower) {
                return Err(Refusal::Origin(o.chars().take(100).collect()));
            }
        }
        match token {
            Some(t) if self.page.matches(t) => {
                if origin.is_none() {
                    Err(Refusal::NoOrigin)
                } else {
                    Ok(PlayerKind::Human)
                }
            }
            Some(t) if self.bot.matches(t) => Ok(PlayerKind::OperatorModel),
            _ => Err(Refusal::Token),
        }
    }
}

/// The page token in a page `GET /` served: the `content` of its
/// `<meta name="playsafe-token" content="…">` (for clients that load the page the way a
/// browser does, such as the tests).
pub fn page_token_of(html: &str) -> Option<&str> {
    let tag = r#"<meta name="playsafe-token" content=""#;
    let start = html.find(tag)? + tag.len();
    let len = html[start..].find('"')?;
    Some(&html[start..start + len])
}

/// The value of `name` in a URL query string (`a=1&token=…`), undecoded (tokens are hex).
pub fn query_param<'a>(query: Option<&'a str>, name: &str) -> Option<&'a str> {
    query?
        .split('&')
        .filter_map(|kv| kv.split_once('='))
        .find(|(k, _)| *k == name)
        .map(|(_, v)| v)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn loopback() -> Access {
        Access::new("127.0.0.1:8080".parse().unwrap(), &[], &[], &[]).unwrap()
    }

    #[test]
    fn tokens_are_random_hex_and_compared_exactly() {
        let (a, b) = (Token::random(), Token::random());
        assert_eq!(a.as_str().len(), 32);
        assert!(a.as_str().chars().all(|c| c.is_ascii_hexdigit()));
        assert_ne!(a, b);
        assert!(a.matches(a.as_str()));
        assert!(!a.matches(b.as_str()));
        assert!(!a.matches(&a.as_str()[..31]));
        assert!(!a.matches(""));
        assert_eq!(format!("{a:?}"), "Token(…)");
    }

    #[test]
    fn the_page_token_from_the_page_is_human_and_the_bot_token_is_the_operator_model() {
        let a = loopback();
        let page = a.page_token().to_string();
        let bot = a.bot_token().to_string();
        let host = Some("127.0.0.1:8080");
        assert_eq!(
            a.admit(host, Some("http://127.0.0.1:8080"), Some(&page)),
            Ok(PlayerKind::Human)
        );
        assert_eq!(
            a.admit(
                Some("localhost:8080"),
                Some("http://LOCALHOST:8080"),
                Some(&page)
            ),
            Ok(PlayerKind::Human)
        );
        assert_eq!(
            a.admit(host, None, Some(&bot)),
            Ok(PlayerKind::OperatorModel)
        );
        // The bot's token from an allowed page is still the operator model.
        assert_eq!(
            a.admit(host, Some("http://127.0.0.1:8080"), Some(&bot)),
            Ok(PlayerKind::OperatorModel)
        );
    }

    #[test]
    fn hostile_origins_hosts_and_tokens_are_refused() {
        let a = loopback();
        let page = a.page_token().to_string();
        let host = Some("127.0.0.1:8080");
        for o in [
            "http://evil.example",
            "null",
            "http://127.0.0.1:8081",
            "https://127.0.0.1:8080",
            "http://127.0.0.1:8080.evil.example",
        ] {
            assert!(
                matches!(a.admit(host, Some(o), Some(&page)), Err(Refusal::Origin(_))),
                "{o}"
            );
        }
        // DNS rebinding: a foreign name that resolves here.
        assert!(matches!(
            a.admit(
                Some("evil.example:8080"),
                Some("http://evil.example:8080"),
                Some(&page)
            ),
            Err(Refusal::Host(_))
        ));
        assert!(matches!(a.check_host(None), Err(Refusal::Host(_))));
        assert_eq!(
            a.admit(host, Some("http://127.0.0.1:8080"), None),
            Err(Refusal::Token)
        );
        assert_eq!(
            a.admit(host, Some("http://127.0.0.1:8080"), Some("00")),
            Err(Refusal::Token)
        );
        // The page token without an Origin: not a browser.
        assert_eq!(a.admit(host, None, Some(&page)), Err(Refusal::NoOrigin));
        // Every refusal explains itself.
        assert!(Refusal::Token.to_string().contains("token"));
    }

    #[test]
    fn an_unspecified_bind_allows_the_machines_names_and_extra_origins() {
        let a = Access::new(
            "0.0.0.0:80".parse().unwrap(),
            &["192.0.2.7".parse().unwrap(), "2001:db8::1".parse().unwrap()],
            &["Lab-Box".into()],
            &["https://play.example.org/".into()],
        )
        .unwrap();
        let page = a.page_token().to_string();
        for (host, origin) in [
            ("192.0.2.7", "http://192.0.2.7"),
            ("192.0.2.7:80", "http://192.0.2.7"),
            ("[2001:db8::1]:80", "http://[2001:db8::1]"),
            ("lab-box", "http://lab-box"),
            ("play.example.org", "https://play.example.org"),
            ("play.example.org:443", "https://play.example.org"),
        ] {
            assert_eq!(
                a.admit(Some(host), Some(origin), Some(&page)),
                Ok(PlayerKind::Human),
                "{host} {origin}"
            );
        }
        assert!(a.check_host(Some("other.example.org")).is_err());
        assert!(parse_origin("ftp://x").is_err());
        assert!(parse_origin("https://x/path").is_err());
        assert!(parse_origin("https://").is_err());
        assert_eq!(parse_origin("HTTPS://X.org/").unwrap(), "https://x.org");
    }

    #[test]
    fn the_served_page_carries_the_page_token() {
        let page = crate::server::INDEX_HTML.replace(crate::server::PAGE_TOKEN_PLACEHOLDER, "ab12");
        assert_eq!(page_token_of(&page), Some("ab12"));
        assert_eq!(page_token_of("<html>"), None);
    }

    #[test]
    fn query_params_are_found_by_name() {
        assert_eq!(query_param(Some("token=ab&x=1"), "token"), Some("ab"));
        assert_eq!(query_param(Some("x=1&token=cd"), "token"), Some("cd"));
        assert_eq!(query_param(Some("tokens=cd"), "token"), None);
        assert_eq!(query_param(None, "token"), None);
    }
}
