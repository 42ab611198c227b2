// ros2 launch's `$(eval)` is Python's eval; only a safe subset is wanted, and no crate is that.
//! `$(eval)`: literals, comparisons and boolean operators only.

/// Bounds the recursion of the substitution and `$(eval)` parsers on hostile input.
pub(crate) const MAX_SUBST_DEPTH: usize = 64;

/// A boolean as substitutions write it (`true`/`false`, not Python's `True`/`False`).
pub(crate) fn bool_text(b: bool) -> String {
    if b { "true" } else { "false" }.to_string()
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Num(f64, String),
    Str(String),
    Bool(bool),
    And,
    Or,
    Not,
    Op(&'static str),
    LParen,
    RParen,
}

#[derive(Debug, Clone, PartialEq)]
enum Ev {
    Num(f64, String),
    Str(String),
    Bool(bool),
}

fn tokenize(e: &str) -> Option<Vec<Tok>> {
    let c: Vec<char> = e.chars().collect();
    let mut toks: Vec<Tok> = Vec::new();
    let mut i = 0;
    while i < c.len() {
        let ch = c[i];
        let operand_expected = matches!(
            toks.last(),
            None | Some(Tok::Op(_) | Tok::And | Tok::Or | Tok::Not | Tok::LParen)
        );
        if ch.is_whitespace() {
            i += 1;
        } else if ch == '(' {
            toks.push(Tok::LParen);
            i += 1;
        } else if ch == ')' {
            toks.push(Tok::RParen);
            i += 1;
        } else if ch == '\'' || ch == '"' {
            let end = c[i + 1..].iter().position(|&q| q == ch)? + i + 1;
            toks.push(Tok::Str(c[i + 1..end].iter().collect()));
            i = end + 1;
        } else if ch.is_ascii_digit()
            || (ch == '.' && c.get(i + 1).is_some_and(char::is_ascii_digit))
            || (ch == '-'
                && operand_expected
                && c.get(i + 1)
                    .is_some_and(|d| d.is_ascii_digit() || *d == '.'))
        {
            let start = i;
            i += 1;
            while i < c.len()
                && (c[i].is_ascii_alphanumeric()
                    || c[i] == '.'
                    || ((c[i] == '-' || c[i] == '+') && matches!(c[i - 1], 'e' | 'E')))
            {
                i += 1;
            }
            let raw: String = c[start..i].iter().collect();
            toks.push(Tok::Num(raw.parse().ok()?, raw));
        } else if ch.is_alphabetic() || ch == '_' {
            let start = i;
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                i += 1;
            }
            let word: String = c[start..i].iter().collect();
            toks.push(match word.as_str() {
                "True" | "true" => Tok::Bool(true),
                "False" | "false" => Tok::Bool(false),
                "and" => Tok::And,
                "or" => Tok::Or,
                "not" => Tok::Not,
                _ => return None,
            });
        } else {
            let two: String = c[i..(i + 2).min(c.len())].iter().collect();
            let op = match two.as_str() {
                "==" => "==",
                "!=" => "!=",
                "<=" => "<=",
                ">=" => ">=",
                _ => match ch {
                    '<' => "<",
                    '>' => ">",
                    _ => return None,
                },
            };
            i += op.len();
            toks.push(Tok::Op(op));
        }
    }
    Some(toks)
}

struct ExprParser {
    toks: Vec<Tok>,
    pos: usize,
}

impl ExprParser {
    fn peek(&self) -> Option<&Tok> {
        self.toks.get(self.pos)
    }

    fn or(&mut self) -> Option<Ev> {
        let mut left = self.and()?;
        while self.peek() == Some(&Tok::Or) {
            self.pos += 1;
            let right = self.and()?;
            left = match (left, right) {
                (Ev::Bool(a), Ev::Bool(b)) => Ev::Bool(a || b),
                _ => return None,
            };
        }
        Some(left)
    }

    fn and(&mut self) -> Option<Ev> {
        let mut left = self.not()?;
        while self.peek() == Some(&Tok::And) {
            self.pos += 1;
            let right = self.not()?;
            left = match (left, right) {
                (Ev::Bool(a), Ev::Bool(b)) => Ev::Bool(a && b),
                _ => return None,
            };
        }
        Some(left)
    }

    fn not(&mut self) -> Option<Ev> {
        if self.peek() == Some(&Tok::Not) {
            self.pos += 1;
            return match self.not()? {
                Ev::Bool(b) => Some(Ev::Bool(!b)),
                _ => None,
            };
        }
        self.comparison()
    }

    fn comparison(&mut self) -> Option<Ev> {
        let left = self.primary()?;
        let Some(Tok::Op(op)) = self.peek().cloned() else {
            return Some(left);
        };
        self.pos += 1;
        let right = self.primary()?;
        let ord = match (&left, &right) {
            (Ev::Num(a, _), Ev::Num(b, _)) => a.partial_cmp(b),
            (Ev::Str(a), Ev::Str(b)) => Some(a.cmp(b)),
            (Ev::Bool(a), Ev::Bool(b)) => Some(a.cmp(b)),
            _ => {
                return match op {
                    "==" => Some(Ev::Bool(false)),
                    "!=" => Some(Ev::Bool(true)),
                    _ => None,
                };
            }
        };
        use std::cmp::Ordering::*;
        Some(Ev::Bool(match op {
            "==" => ord == Some(Equal),
            "!=" => ord != Some(Equal),
            "<" => ord == Some(Less),
            "<=" => matches!(ord, Some(Less | Equal)),
            ">" => ord == Some(Greater),
            _ => matches!(ord, Some(Greater | Equal)),
        }))
    }

    fn primary(&mut self) -> Option<Ev> {
        let tok = self.peek()?.clone();
        self.pos += 1;
        match tok {
            Tok::Num(x, raw) => Some(Ev::Num(x, raw)),
            Tok::Str(s) => Some(Ev::Str(s)),
            Tok::Bool(b) => Some(Ev::Bool(b)),
            Tok::LParen => {
                let v = self.or()?;
                (self.peek() == Some(&Tok::RParen)).then(|| {
                    self.pos += 1;
                    v
                })
            }
            _ => None,
        }
    }
}

/// Evaluates a `$(eval)` expression; `None` if it is outside the supported subset.
pub(crate) fn eval_expr(expr: &str) -> Option<String> {
    let toks = tokenize(expr)?;
    if toks.is_empty() {
        return None;
    }
    let nesting = toks
        .iter()
        .filter(|t| matches!(t, Tok::LParen | Tok::Not))
        .count();
    if nesting > MAX_SUBST_DEPTH {
        return None;
    }
    let mut p = ExprParser { toks, pos: 0 };
    let v = p.or()?;
    if p.pos != p.toks.len() {
        return None;
    }
    Some(match v {
        Ev::Bool(b) => bool_text(b),
        Ev::Num(_, raw) => raw,
        Ev::Str(s) => s,
    })
}
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eval_subset() {
        let cases = [
            ("1 == 1", "true"),
            ("1 == 1.0", "true"),
            ("'a' != 'b'", "true"),
            ("2 < 1", "false"),
            ("-1 < 0", "true"),
            ("True and not False", "true"),
            ("(1 > 2) or (3 >= 3)", "true"),
            ("'x' == 1", "false"),
            ("3.5", "3.5"),
            ("'text'", "text"),
            ("false", "false"),
        ];
        for (e, want) in cases {
            assert_eq!(eval_expr(e).as_deref(), Some(want), "{e}");
        }
        for e in [
            "",
            "1 +",
            "x",
            "(1 == 1",
            "1 == 1 == 1",
            "'a' and True",
            "1 2",
        ] {
            assert_eq!(eval_expr(e), None, "{e}");
        }
    }
}
