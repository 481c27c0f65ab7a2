//! The XML-RPC subset the ROS 1 master and slave APIs use: `int`/`i4`, `boolean`, `string`,
//! `double`, `array` and `struct` values over HTTP/1.x POST, one call per connection.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::string::{String, ToString};
use std::time::Duration;
use std::vec::Vec;
use std::{format, vec};

/// An XML-RPC value.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// `int` / `i4`.
    Int(i32),
    /// `boolean`.
    Bool(bool),
    /// `string` (and an untyped value).
    Str(String),
    /// `double`.
    Double(f64),
    /// `array`.
    Array(Vec<Value>),
    /// `struct` (member order kept).
    Struct(Vec<(String, Value)>),
}

impl Value {
    /// The integer, if this is one.
    pub fn as_int(&self) -> Option<i32> {
        if let Value::Int(v) = self { Some(*v) } else { None }
    }
    /// The string, if this is one.
    pub fn as_str(&self) -> Option<&str> {
        if let Value::Str(v) = self { Some(v) } else { None }
    }
    /// The elements, if this is an array.
    pub fn as_array(&self) -> Option<&[Value]> {
        if let Value::Array(v) = self { Some(v) } else { None }
    }
    fn write(&self, out: &mut String) {
        out.push_str("<value>");
        match self {
            Value::Int(v) => out.push_str(&format!("<int>{v}</int>")),
            Value::Bool(v) => out.push_str(&format!("<boolean>{}</boolean>", u8::from(*v))),
            Value::Str(v) => {
                out.push_str("<string>");
                escape(v, out);
                out.push_str("</string>");
            }
            Value::Double(v) => out.push_str(&format!("<double>{v:?}</double>")),
            Value::Array(v) => {
                out.push_str("<array><data>");
                for x in v {
                    x.write(out);
                }
                out.push_str("</data></array>");
            }
            Value::Struct(v) => {
                out.push_str("<struct>");
                for (k, x) in v {
                    out.push_str("<member><name>");
                    escape(k, out);
                    out.push_str("</name>");
                    x.write(out);
                    out.push_str("</member>");
                }
                out.push_str("</struct>");
            }
        }
        out.push_str("</value>");
    }
}

impl From<&str> for Value {
    fn from(s: &str) -> Self {
        Value::Str(s.into())
    }
}

impl From<i32> for Value {
    fn from(v: i32) -> Self {
        Value::Int(v)
    }
}

fn escape(s: &str, out: &mut String) {
    for c in s.chars() {
        match c {
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '&' => out.push_str("&amp;"),
            c => out.push(c),
        }
    }
}

fn unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}

/// Why an XML-RPC exchange failed.
#[derive(Clone, Debug, PartialEq)]
pub enum RpcError {
    /// The connection failed or timed out.
    Io(String),
    /// The reply was not HTTP 200 or not well-formed XML-RPC.
    Malformed(String),
    /// The server answered with a fault.
    Fault(String),
    /// A ROS API call answered with a code other than 1 (`[code, status, value]`).
    Ros(i32, String),
}

impl core::fmt::Display for RpcError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RpcError::Io(e) => write!(f, "XML-RPC connection: {e}"),
            RpcError::Malformed(e) => write!(f, "malformed XML-RPC: {e}"),
            RpcError::Fault(e) => write!(f, "XML-RPC fault: {e}"),
            RpcError::Ros(c, s) => write!(f, "ROS API error {c}: {s}"),
        }
    }
}

impl std::error::Error for RpcError {}

fn malformed(what: &str) -> RpcError {
    RpcError::Malformed(what.into())
}

/// The body of a call of `method` with `params`.
pub fn encode_call(method: &str, params: &[Value]) -> String {
    let mut out = String::from("<?xml version=\"1.0\"?><methodCall><methodName>");
    escape(method, &mut out);
    out.push_str("</methodName><params>");
    for p in params {
        out.push_str("<param>");
        p.write(&mut out);
        out.push_str("</param>");
    }
    out.push_str("</params></methodCall>");
    out
}

/// The body of a successful response holding `value`.
pub fn encode_response(value: &Value) -> String {
    let mut out = String::from("<?xml version=\"1.0\"?><methodResponse><params><param>");
    value.write(&mut out);
    out.push_str("</param></params></methodResponse>");
    out
}

#[derive(Clone, Debug, PartialEq)]
enum Token {
    Open(String),
    Close(String),
    Text(String),
}

fn tokens(xml: &str) -> Result<Vec<Token>, RpcError> {
    let mut out = Vec::new();
    let mut rest = xml;
    while !rest.is_empty() {
        if let Some(after) = rest.strip_prefix('<') {
            let end = after.find('>').ok_or_else(|| malformed("unterminated tag"))?;
            let tag = after.get(..end).unwrap_or_default();
            rest = after.get(end + 1..).unwrap_or_default();
            if tag.starts_with('?') || tag.starts_with('!') {
                continue;
            }
            if let Some(name) = tag.strip_prefix('/') {
                out.push(Token::Close(name.trim().into()));
            } else if let Some(name) = tag.strip_suffix('/') {
                let name = name.split_whitespace().next().unwrap_or_default();
                out.push(Token::Open(name.into()));
                out.push(Token::Close(name.into()));
            } else {
                let name = tag.split_whitespace().next().unwrap_or_default();
                out.push(Token::Open(name.into()));
            }
        } else {
            let end = rest.find('<').unwrap_or(rest.len());
            out.push(Token::Text(unescape(rest.get(..end).unwrap_or_default())));
            rest = rest.get(end..).unwrap_or_default();
        }
    }
    Ok(out)
}

struct Parser {
    toks: Vec<Token>,
    at: usize,
}

impl Parser {
    fn new(xml: &str) -> Result<Self, RpcError> {
        Ok(Self { toks: tokens(xml)?, at: 0 })
    }
    /// The next token, skipping whitespace-only text.
    fn peek(&mut self) -> Option<&Token> {
        while let Some(Token::Text(t)) = self.toks.get(self.at) {
            if !t.trim().is_empty() {
                break;
            }
            self.at += 1;
        }
        self.toks.get(self.at)
    }
    fn next(&mut self) -> Option<Token> {
        self.peek()?;
        let t = self.toks.get(self.at).cloned();
        self.at += 1;
        t
    }
    fn open(&mut self, name: &str) -> Result<(), RpcError> {
        match self.next() {
            Some(Token::Open(n)) if n == name => Ok(()),
            t => Err(RpcError::Malformed(format!("expected <{name}>, found {t:?}"))),
        }
    }
    fn close(&mut self, name: &str) -> Result<(), RpcError> {
        match self.next() {
            Some(Token::Close(n)) if n == name => Ok(()),
            t => Err(RpcError::Malformed(format!("expected </{name}>, found {t:?}"))),
        }
    }
    fn is_open(&mut self, name: &str) -> bool {
        matches!(self.peek(), Some(Token::Open(n)) if n == name)
    }
    /// Raw text up to the closing tag `name` (whitespace kept: strings are significant).
    fn text(&mut self, name: &str) -> Result<String, RpcError> {
        let mut s = String::new();
        while let Some(Token::Text(t)) = self.toks.get(self.at) {
            s.push_str(t);
            self.at += 1;
        }
        self.close(name)?;
        Ok(s)
    }
    fn value(&mut self) -> Result<Value, RpcError> {
        self.open("value")?;
        // An untyped value is a string; keep its whitespace.
        if let Some(Token::Text(_) | Token::Close(_)) = self.toks.get(self.at) {
            let mut s = String::new();
            while let Some(Token::Text(t)) = self.toks.get(self.at) {
                s.push_str(t);
                self.at += 1;
            }
            if matches!(self.toks.get(self.at), Some(Token::Close(n)) if n == "value") {
                self.at += 1;
                return Ok(Value::Str(s));
            }
        }
        let v = match self.next() {
            Some(Token::Open(t)) => match t.as_str() {
                "int" | "i4" => {
                    let s = self.text(&t)?;
                    Value::Int(s.trim().parse().map_err(|_| malformed("bad int"))?)
                }
                "boolean" => Value::Bool(self.text(&t)?.trim() == "1"),
                "string" => Value::Str(self.text(&t)?),
                "double" => Value::Double(
                    self.text(&t)?.trim().parse().map_err(|_| malformed("bad double"))?,
                ),
                "array" => {
                    self.open("data")?;
                    let mut v = Vec::new();
                    while self.is_open("value") {
                        v.push(self.value()?);
                    }
                    self.close("data")?;
                    self.close("array")?;
                    Value::Array(v)
                }
                "struct" => {
                    let mut v = Vec::new();
                    while self.is_open("member") {
                        self.open("member")?;
                        self.open("name")?;
                        let k = self.text("name")?;
                        v.push((k, self.value()?));
                        self.close("member")?;
                    }
                    self.close("struct")?;
                    Value::Struct(v)
                }
                other => return Err(RpcError::Malformed(format!("unsupported type <{other}>"))),
            },
            t => return Err(RpcError::Malformed(format!("expected a value, found {t:?}"))),
        };
        self.close("value")?;
        Ok(v)
    }
}

/// The method name and parameters of a call body.
///
/// # Errors
/// [`RpcError::Malformed`].
pub fn parse_call(xml: &str) -> Result<(String, Vec<Value>), RpcError> {
    let mut p = Parser::new(xml)?;
    p.open("methodCall")?;
    p.open("methodName")?;
    let name = p.text("methodName")?.trim().to_string();
    let mut params = Vec::new();
    if p.is_open("params") {
        p.open("params")?;
        while p.is_open("param") {
            p.open("param")?;
            params.push(p.value()?);
            p.close("param")?;
        }
        p.close("params")?;
    }
    p.close("methodCall")?;
    Ok((name, params))
}

/// The value of a response body.
///
/// # Errors
/// [`RpcError::Malformed`], or [`RpcError::Fault`] for a fault response.
pub fn parse_response(xml: &str) -> Result<Value, RpcError> {
    let mut p = Parser::new(xml)?;
    p.open("methodResponse")?;
    if p.is_open("fault") {
        p.open("fault")?;
        let v = p.value()?;
        return Err(RpcError::Fault(format!("{v:?}")));
    }
    p.open("params")?;
    p.open("param")?;
    let v = p.value()?;
    p.close("param")?;
    p.close("params")?;
    p.close("methodResponse")?;
    Ok(v)
}

/// `host:port` of an `http://host:port/` URI.
///
/// # Errors
/// [`RpcError::Malformed`] for another scheme or no port; [`RpcError::Io`] when the host does
/// not resolve.
pub fn resolve(uri: &str) -> Result<SocketAddr, RpcError> {
    let rest = uri.strip_prefix("http://").ok_or_else(|| malformed("not an http:// URI"))?;
    let hostport = rest.split('/').next().unwrap_or_default();
    hostport
        .to_socket_addrs()
        .map_err(|e| RpcError::Io(format!("{uri}: {e}")))?
        .next()
        .ok_or_else(|| RpcError::Io(format!("{uri}: no address")))
}

/// The body of an HTTP message read from `stream` (headers up to the blank line, then
/// `Content-Length` bytes, or up to the end without one). At most 16 MiB.
fn read_http(stream: &mut TcpStream) -> Result<(String, String), RpcError> {
    let io = |e: std::io::Error| RpcError::Io(e.to_string());
    let mut buf = Vec::new();
    let mut chunk = [0u8; 4096];
    let head_end = loop {
        if let Some(i) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            break i + 4;
        }
        let n = stream.read(&mut chunk).map_err(io)?;
        if n == 0 {
            return Err(malformed("connection closed inside the HTTP header"));
        }
        buf.extend_from_slice(chunk.get(..n).unwrap_or_default());
        if buf.len() > 1 << 16 {
            return Err(malformed("HTTP header over 64 KiB"));
        }
    };
    let head = String::from_utf8_lossy(buf.get(..head_end).unwrap_or_default()).into_owned();
    let length = head.lines().find_map(|l| {
        let (k, v) = l.split_once(':')?;
        k.trim().eq_ignore_ascii_case("content-length").then(|| v.trim().parse::<usize>().ok())?
    });
    let mut body = buf.get(head_end..).unwrap_or_default().to_vec();
    const MAX: usize = 16 << 20;
    match length {
        Some(n) if n > MAX => return Err(malformed("HTTP body over 16 MiB")),
        Some(n) => {
            while body.len() < n {
                let k = stream.read(&mut chunk).map_err(io)?;
                if k == 0 {
                    return Err(malformed("connection closed inside the HTTP body"));
                }
                body.extend_from_slice(chunk.get(..k).unwrap_or_default());
            }
            body.truncate(n);
        }
        None => {
            stream.take(MAX as u64).read_to_end(&mut body).map_err(io)?;
        }
    }
    let body = String::from_utf8(body).map_err(|_| malformed("body not UTF-8"))?;
    Ok((head, body))
}

/// Calls `method` at the XML-RPC server `uri` and returns its value; every step is bounded by
/// `timeout`.
///
/// # Errors
/// [`RpcError`].
pub fn call(
    uri: &str,
    method: &str,
    params: &[Value],
    timeout: Duration,
) -> Result<Value, RpcError> {
    let addr = resolve(uri)?;
    let io = |e: std::io::Error| RpcError::Io(format!("{uri}: {e}"));
    let mut s = TcpStream::connect_timeout(&addr, timeout).map_err(io)?;
    s.set_read_timeout(Some(timeout)).map_err(io)?;
    s.set_write_timeout(Some(timeout)).map_err(io)?;
    let body = encode_call(method, params);
    let req = format!(
        "POST /RPC2 HTTP/1.1\r\nHost: {addr}\r\nContent-Type: text/xml\r\nContent-Length: {}\r\n\
         Connection: close\r\n\r\n{body}",
        body.len()
    );
    s.write_all(req.as_bytes()).map_err(io)?;
    let (head, body) = read_http(&mut s)?;
    if head.lines().next().is_none_or(|l| l.split_whitespace().nth(1) != Some("200")) {
        return Err(RpcError::Malformed(format!(
            "HTTP status {:?}",
            head.lines().next().unwrap_or_default()
        )));
    }
    parse_response(&body)
}

/// Calls a ROS API `method` (whose reply is `[code, status, value]`) and returns the value.
///
/// # Errors
/// [`RpcError::Ros`] for a code other than 1; [`RpcError`] otherwise.
pub fn call_ros(
    uri: &str,
    method: &str,
    params: &[Value],
    timeout: Duration,
) -> Result<Value, RpcError> {
    let v = call(uri, method, params, timeout)?;
    let [code, status, value] = v.as_array().unwrap_or_default() else {
        return Err(malformed("a ROS API reply is not [code, status, value]"));
    };
    match code.as_int() {
        Some(1) => Ok(value.clone()),
        Some(c) => Err(RpcError::Ros(c, status.as_str().unwrap_or_default().into())),
        None => Err(malformed("a ROS API reply's code is not an int")),
    }
}

/// Serves one call on `stream`: reads it, answers with `handler`'s value (or a fault).
///
/// # Errors
/// [`RpcError::Io`] / [`RpcError::Malformed`] for what could not be read or written.
pub fn serve_one(
    stream: &mut TcpStream,
    handler: &mut dyn FnMut(&str, &[Value]) -> Value,
) -> Result<(), RpcError> {
    let (_, body) = read_http(stream)?;
    let reply = match parse_call(&body) {
        Ok((method, params)) => encode_response(&handler(&method, &params)),
        Err(e) => {
            let fault = Value::Struct(vec![
                ("faultCode".into(), Value::Int(-32700)),
                ("faultString".into(), Value::Str(e.to_string())),
            ]);
            let mut out = String::from("<?xml version=\"1.0\"?><methodResponse><fault>");
            fault.write(&mut out);
            out.push_str("</fault></methodResponse>");
            out
        }
    };
    let resp = format!(
        "HTTP/1.0 200 OK\r\nContent-Type: text/xml\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{reply}",
        reply.len()
    );
    stream.write_all(resp.as_bytes()).map_err(|e| RpcError::Io(e.to_string()))
}

/// A ROS API reply: `[1, status, value]`.
pub fn ok(status: &str, value: Value) -> Value {
    Value::Array(vec![Value::Int(1), status.into(), value])
}

/// A ROS API error reply: `[-1, status, 0]`.
pub fn err(status: &str) -> Value {
    Value::Array(vec![Value::Int(-1), status.into(), Value::Int(0)])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_call_round_trips_and_python_style_responses_parse() {
        let params = [
            Value::from("/ramm"),
            Value::from("/hsrb/odom"),
            Value::Array(vec![Value::Array(vec!["TCPROS".into()])]),
            Value::Int(-3),
            Value::Double(0.5),
            Value::Bool(true),
            Value::from("a < b & c"),
        ];
        let (m, p) = parse_call(&encode_call("requestTopic", &params)).unwrap();
        assert_eq!(m, "requestTopic");
        assert_eq!(p, params);
        // Python's xmlrpc.server writes newlines between tags, untyped strings and empty strings.
        let py = "<?xml version='1.0'?>\n<methodResponse>\n<params>\n<param>\n<value><array><data>\n\
                  <value><int>1</int></value>\n<value><string></string></value>\n\
                  <value><array><data>\n<value>http://h:1/</value>\n<value><string/></value>\n\
                  </data></array></value>\n</data></array></value>\n</param>\n</params>\n</methodResponse>\n";
        assert_eq!(
            parse_response(py).unwrap(),
            Value::Array(vec![
                Value::Int(1),
                Value::Str(String::new()),
                Value::Array(vec![Value::from("http://h:1/"), Value::Str(String::new())]),
            ])
        );
    }

    #[test]
    fn malformed_xml_and_faults_are_errors() {
        assert!(parse_response("<methodResponse><params>").is_err());
        assert!(parse_call("<methodCall><methodName>x</methodName><params><param><value><int>z</int></value></param></params></methodCall>").is_err());
        let fault = "<methodResponse><fault><value><struct><member><name>faultCode</name><value><int>1</int></value></member></struct></value></fault></methodResponse>";
        assert!(matches!(parse_response(fault), Err(RpcError::Fault(_))));
        assert!(resolve("ftp://x:1").is_err());
    }
}
