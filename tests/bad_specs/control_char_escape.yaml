# expect: 4:14: error: strings in specs may not contain control characters (found '\x1b')
rigc: 1
name: bad
description: "\e]0;owned\a\e[2J"
