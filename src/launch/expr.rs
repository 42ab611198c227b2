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

/// The tokens of `e`, each with the character it starts at; `Err` is where `e` stops being
/// one of them.
fn tokenize(e: &str) -> Result<Vec<(usize, Tok)>, usize> {
    let c: Vec<char> = e.chars().collect();
    let mut toks: Vec<(usize, Tok)> = Vec::new();
    let mut i = 0;
    while i < c.len() {
        let (ch, start) = (c[i], i);
        let operand_expected = matches!(
            toks.last(),
            None | Some((_, Tok::Op(_) | Tok::And | Tok::Or | Tok::Not | Tok::LParen))
        );
        let tok = if ch.is_whitespace() {
            i += 1;
            continue;
        } else if ch == '(' {
            i += 1;
            Tok::LParen
        } else if ch == ')' {
            i += 1;
            Tok::RParen
        } else if ch == '\'' || ch == '"' {
            let end = c[i + 1..].iter().position(|&q| q == ch).ok_or(i)? + i + 1;
            i = end + 1;
            Tok::Str(c[start + 1..end].iter().collect())
        } else if ch.is_ascii_digit()
            || (ch == '.' && c.get(i + 1).is_some_and(char::is_ascii_digit))
            || (ch == '-'
                && operand_expected
                && c.get(i + 1)
                    .is_some_and(|d| d.is_ascii_digit() || *d == '.'))
        {
            i += 1;
            while i < c.len()
                && (c[i].is_ascii_alphanumeric()
                    || c[i] == '.'
                    || ((c[i] == '-' || c[i] == '+') && matches!(c[i - 1], 'e' | 'E')))
            {
                i += 1;
            }
            let raw: String = c[start..i].iter().collect();
            Tok::Num(raw.parse().map_err(|_| start)?, raw)
        } else if ch.is_alphabetic() || ch == '_' {
            while i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
                i += 1;
            }
            match c[start..i].iter().collect::<String>().as_str() {
                "True" | "true" => Tok::Bool(true),
                "False" | "false" => Tok::Bool(false),
                "and" => Tok::And,
                "or" => Tok::Or,
                "not" => Tok::Not,
                _ => return Err(start),
            }
        } else {
            let two: String = c[i..(i + 2).min(c.len())].iter().collect();
            let ops = ["==", "!=", "<=", ">=", "<", ">"];
            let Some(op) = ops.into_iter().find(|op| two.starts_with(op)) else {
                return Err(start);
            };
            i += op.len();
            Tok::Op(op)
        };
        toks.push((start, tok));
    }
    Ok(toks)
}

struct ExprParser {
    toks: Vec<(usize, Tok)>,
    pos: usize,
}

impl ExprParser {
    fn peek(&self) -> Option<&Tok> {
        self.toks.get(self.pos).map(|(_, t)| t)
    }

    fn or(&mut self) -> Option<Ev> {
        self.chain(Tok::Or, Self::and, |a, b| a || b)
    }

    fn and(&mut self) -> Option<Ev> {
        self.chain(Tok::And, Self::not, |a, b| a && b)
    }

    /// Operands parsed by `operand`, joined by the boolean operator `op`.
    fn chain(
        &mut self,
        op: Tok,
        operand: fn(&mut Self) -> Option<Ev>,
        apply: fn(bool, bool) -> bool,
    ) -> Option<Ev> {
        let mut left = operand(self)?;
        while self.peek() == Some(&op) {
            self.pos += 1;
            left = match (left, operand(self)?) {
                (Ev::Bool(a), Ev::Bool(b)) => Ev::Bool(apply(a, b)),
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
            // Not an operand: evaluation stops at this token.
            _ => {
                self.pos -= 1;
                None
            }
        }
    }
}

/// Evaluates a `$(eval)` expression; `Err` is the character where evaluation stopped outside
/// the supported subset (the expression's length when that is at its end).
pub(crate) fn eval_expr(expr: &str) -> Result<String, usize> {
    let toks = tokenize(expr)?;
    let mut nesting = toks
        .iter()
        .filter(|(_, t)| matches!(t, Tok::LParen | Tok::Not));
    if let Some((at, _)) = nesting.nth(MAX_SUBST_DEPTH) {
        return Err(*at);
    }
    let (mut p, end) = (ExprParser { toks, pos: 0 }, expr.chars().count());
    match p.or() {
        Some(v) if p.pos == p.toks.len() => Ok(match v {
            Ev::Bool(b) => bool_text(b),
            Ev::Num(_, raw) => raw,
            Ev::Str(s) => s,
        }),
        _ => Err(p.toks.get(p.pos).map_or(end, |(at, _)| *at)),
    }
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
            assert_eq!(eval_expr(e).as_deref(), Ok(want), "{e}");
        }
        for (e, at) in [
            ("", 0),
            ("1 +", 2),
            ("x", 0),
            ("(1 == 1", 7),
            ("1 == 1 == 1", 7),
            ("'a' and True", 12),
            ("1 2", 2),
        ] {
            assert_eq!(eval_expr(e), Err(at), "{e}");
        }
    }
}
