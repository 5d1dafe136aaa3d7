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

/// HTML of one line of text with Markdown `code` spans: the text between a pair of
/// backticks becomes a `<code>` element, everything is escaped ([`escape_html`]), and a
/// backtick without a partner is kept as a literal backtick (as Markdown does).
pub fn inline_html(text: &str) -> String {
    let parts: Vec<&str> = text.split('`').collect();
    // An odd number of backticks leaves the last one unpaired: its part is plain text.
    let paired = if parts.len().is_multiple_of(2) {
        parts.len() - 2
    } else {
        parts.len() - 1
    };
    let mut out = String::new();
    for (i, part) in parts.iter().enumerate() {
        if i > paired {
            out.push('`');
            out.push_str(&escape_html(part));
        } else if i % 2 == 1 {
            out.push_str(&format!("<code>{}</code>", escape_html(part)));
        } else {
            out.push_str(&escape_html(part));
        }
    }
    out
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
