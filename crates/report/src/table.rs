//! A table of text cells rendered as Markdown and HTML, and the CSV encoding of a polars
//! `DataFrame` with fixed options (one thread, fixed float precision).

use polars::prelude::*;

use crate::error::ReportError;

/// Horizontal alignment of a column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Align {
    /// Text: left-aligned.
    Left,
    /// Numbers: right-aligned.
    Right,
}

/// A rectangular table of already formatted cells.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TextTable {
    /// Column headers.
    pub header: Vec<String>,
    /// Alignment of each column.
    pub align: Vec<Align>,
    /// Rows, each as long as `header`.
    pub rows: Vec<Vec<String>>,
}

impl TextTable {
    /// A GitHub-flavoured Markdown table, one line per row, ending with a newline.
    pub fn to_markdown(&self) -> String {
        let line = |cells: &[String]| {
            let cells: Vec<String> = cells.iter().map(|c| c.replace('|', "\\|")).collect();
            format!("| {} |\n", cells.join(" | "))
        };
        let mut out = line(&self.header);
        let rule: Vec<String> = self
            .align
            .iter()
            .map(|a| match a {
                Align::Left => ":---".to_owned(),
                Align::Right => "---:".to_owned(),
            })
            .collect();
        out.push_str(&format!("|{}|\n", rule.join("|")));
        for row in &self.rows {
            out.push_str(&line(row));
        }
        out
    }

    /// An HTML `<table>` with escaped cells; `code` spans in backticks become `<code>`
    /// elements ([`inline_html`]), as they are in the Markdown.
    pub fn to_html(&self) -> String {
        let class = |a: &Align| match a {
            Align::Left => "l",
            Align::Right => "r",
        };
        let mut out = String::from("<table>\n<thead><tr>");
        for (h, a) in self.header.iter().zip(&self.align) {
            out.push_str(&format!(
                "<th class=\"{}\">{}</th>",
                class(a),
                inline_html(h)
            ));
        }
        out.push_str("</tr></thead>\n<tbody>\n");
        for row in &self.rows {
            out.push_str("<tr>");
            for (c, a) in row.iter().zip(&self.align) {
                out.push_str(&format!(
                    "<td class=\"{}\">{}</td>",
                    class(a),
                    inline_html(c)
                ));
            }
            out.push_str("</tr>\n");
        }
        out.push_str("</tbody>\n</table>\n");
        out
    }
}

/// HTML of one line of the report's inline Markdown, everything escaped
/// ([`escape_html`]): `code` spans (their text literal), `**strong**`, `*emphasis*`
/// and `[links](url)`. A marker without a partner is kept as the literal character, as
/// Markdown keeps it; `*` and `**` open only before a non-space and close only after
/// one, so `2 * 3` stays arithmetic.
pub fn inline_html(text: &str) -> String {
    let mut out = String::new();
    render_inline(text, &mut out);
    out
}

fn render_inline(text: &str, out: &mut String) {
    let mut rest = text;
    while let Some(c) = rest.chars().next() {
        let taken = match c {
            '`' => code_span(rest, out),
            '*' if rest.starts_with("**") => delimited(rest, "**", "strong", out),
            '*' => delimited(rest, "*", "em", out),
            '[' => link(rest, out),
            _ => None,
        };
        let used = taken.unwrap_or_else(|| {
            out.push_str(&escape_html(&rest[..c.len_utf8()]));
            c.len_utf8()
        });
        rest = &rest[used..];
    }
}

/// `` `code` `` at the start of `text`: renders it and returns the bytes used.
fn code_span(text: &str, out: &mut String) -> Option<usize> {
    let end = text[1..].find('`')? + 1;
    out.push_str(&format!("<code>{}</code>", escape_html(&text[1..end])));
    Some(end + 1)
}

/// `marker inner marker` at the start of `text` as `<tag>`, the inner text rendered in
/// turn; the inner text starts and ends with a non-space.
fn delimited(text: &str, marker: &str, tag: &str, out: &mut String) -> Option<usize> {
    let body = &text[marker.len()..];
    if body.starts_with(char::is_whitespace) || body.starts_with('*') {
        return None;
    }
    let mut from = 0;
    let end = loop {
        let at = from + body[from..].find(marker)?;
        let before = body[..at].chars().last()?;
        // A single `*` next to another is part of a `**`, not a closer of emphasis.
        let doubled = marker == "*" && body[at + 1..].starts_with('*');
        if !before.is_whitespace() && !doubled {
            break at;
        }
        from = at + marker.len() + usize::from(doubled);
    };
    out.push_str(&format!("<{tag}>"));
    render_inline(&body[..end], out);
    out.push_str(&format!("</{tag}>"));
    Some(marker.len() * 2 + end)
}

/// `[text](url)` at the start of `text` as a link, the text rendered in turn.
fn link(text: &str, out: &mut String) -> Option<usize> {
    let close = text.find("](")?;
    let url_len = text[close + 2..].find(')')?;
    let url = &text[close + 2..close + 2 + url_len];
    if url.is_empty() || url.contains(char::is_whitespace) || text[1..close].contains('[') {
        return None;
    }
    out.push_str(&format!("<a href=\"{}\">", escape_html(url)));
    render_inline(&text[1..close], out);
    out.push_str("</a>");
    Some(close + 2 + url_len + 1)
}

/// Escapes `&`, `<`, `>` and `"` for HTML text and attribute values.
pub fn escape_html(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Decimals of every float in the CSV files.
pub const CSV_DECIMALS: usize = 3;

/// A data frame as CSV bytes: header line, comma separator, `\n` line ends, floats with
/// [`CSV_DECIMALS`] decimals, nulls as empty fields, written by one thread.
pub fn csv_bytes(mut df: DataFrame, table: &'static str) -> Result<Vec<u8>, ReportError> {
    let mut buf = Vec::new();
    CsvWriter::new(&mut buf)
        .include_header(true)
        .with_float_precision(Some(CSV_DECIMALS))
        .n_threads(1)
        .finish(&mut df)
        .map_err(|source| ReportError::Table { table, source })?;
    Ok(buf)
}

/// A data frame from columns, naming `table` in errors.
pub fn frame(columns: Vec<Column>, table: &'static str) -> Result<DataFrame, ReportError> {
    DataFrame::new_infer_height(columns).map_err(|source| ReportError::Table { table, source })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> TextTable {
        TextTable {
            header: vec!["model".into(), "error (%)".into()],
            align: vec![Align::Left, Align::Right],
            rows: vec![
                vec!["a|b".into(), "1.0".into()],
                vec!["<c>".into(), "-".into()],
            ],
        }
    }

    #[test]
    fn markdown_has_alignment_row_and_escaped_pipes() {
        assert_eq!(
            table().to_markdown(),
            "| model | error (%) |\n|:---|---:|\n| a\\|b | 1.0 |\n| <c> | - |\n"
        );
    }

    #[test]
    fn html_escapes_cells() {
        let html = table().to_html();
        assert!(html.contains("<td class=\"l\">&lt;c&gt;</td><td class=\"r\">-</td>"));
        assert!(html.contains("<th class=\"r\">error (%)</th>"));
    }

    #[test]
    fn html_renders_code_spans_without_backticks() {
        let t = TextTable {
            header: vec!["`run`".into()],
            align: vec![Align::Left],
            rows: vec![vec!["`base-s0` & <x>".into()], vec!["odd ` tick".into()]],
        };
        let html = t.to_html();
        assert!(
            html.contains("<th class=\"l\"><code>run</code></th>"),
            "{html}"
        );
        assert!(
            html.contains("<td class=\"l\"><code>base-s0</code> &amp; &lt;x&gt;</td>"),
            "{html}"
        );
        // An unpaired backtick stays literal.
        assert!(html.contains("<td class=\"l\">odd ` tick</td>"), "{html}");
    }

    #[test]
    fn inline_html_pairs_backticks_left_to_right() {
        assert_eq!(inline_html("plain"), "plain");
        assert_eq!(
            inline_html("`a` and `b`"),
            "<code>a</code> and <code>b</code>"
        );
        assert_eq!(inline_html("`a` and `b"), "<code>a</code> and `b");
        assert_eq!(inline_html("x`"), "x`");
        assert_eq!(inline_html(""), "");
    }

    #[test]
    fn inline_html_renders_emphasis_and_links_and_leaves_lone_markers() {
        // What the Claims table writes.
        assert_eq!(
            inline_html("**within noise**"),
            "<strong>within noise</strong>"
        );
        assert_eq!(
            inline_html("*a* and **b `c*`**"),
            "<em>a</em> and <strong>b <code>c*</code></strong>"
        );
        // Emphasis around strong text: the `**` inside are not closers of the `*`.
        assert_eq!(
            inline_html("*a **b** c*"),
            "<em>a <strong>b</strong> c</em>"
        );
        assert_eq!(
            inline_html("see [the log](run.mcap) & more"),
            "see <a href=\"run.mcap\">the log</a> &amp; more"
        );
        // Arithmetic and unpaired markers stay literal.
        assert_eq!(inline_html("2 * 3 * 4"), "2 * 3 * 4");
        assert_eq!(inline_html("**open"), "**open");
        assert_eq!(inline_html("[x] (y)"), "[x] (y)");
        assert_eq!(inline_html("[x](a b)"), "[x](a b)");
        assert_eq!(inline_html("a*"), "a*");
    }

    #[test]
    fn csv_has_fixed_precision_and_empty_nulls() {
        let df = frame(
            vec![
                Column::new("name".into(), ["x", "y"]),
                Column::new("v".into(), [Some(56.666_666_f64), None]),
            ],
            "t.csv",
        )
        .unwrap();
        let csv = String::from_utf8(csv_bytes(df, "t.csv").unwrap()).unwrap();
        assert_eq!(csv, "name,v\nx,56.667\ny,\n");
    }
}
