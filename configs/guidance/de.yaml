# Was semnav sagt, auf Deutsch (a translation of en.yaml).
language: de
espeak_voice: de
decimal: ","
sectors: {ahead: 20, front: 60, side: 120, back: 160}
directions:
  ahead: geradeaus
  front-left: vorne links
  front-right: vorne rechts
  left: links
  right: rechts
  behind-left: hinten links
  behind-right: hinten rechts
  behind: hinten
units:
  metres: {one: "{n} Meter", many: "{n} Meter"}
  feet: {one: "{n} Fuß", many: "{n} Fuß"}
  steps: {one: "{n} Schritt", many: "{n} Schritte"}
templates:
  object: "{name}, {direction}, {distance}"
  object_clock: "{name} auf {hour} Uhr, {distance}"
  warning: "{name}, {direction}, {distance}"
  path_clear: "Weg frei"
  tracking_lost: "Position verloren, Führung angehalten"
  tracking_back: "Position gefunden, Führung an"
  answer: "{name}, {distance}, auf {hour} Uhr"
  answer_more: "{count} {plural}; am nächsten: {distance}, auf {hour} Uhr"
  not_in_map: "{Query} ist nicht auf der Karte"
  no_pose: "{name} auf der Karte, aber die letzte Position ist unbekannt"
  unknown_question: "Ich kann suchen: {known}; oder fragen Sie, was in der Nähe ist"
  around: "um Sie herum: {items}"
  nothing_around: "nichts auf der Karte bis {distance} um Sie herum"
  ahead: "vor Ihnen: {items}"
  nothing_ahead: "nichts auf der Karte bis {distance} vor Ihnen"
  position_unknown: "die letzte Position ist unbekannt"
around: [herum, umgebung, nähe, nahe, umkreis, hier, neben]
# Words for whatever is there: with an "around" word they ask what is around.
anything: [etwas, ding, dinge]
ahead: [vor mir, vor uns, vorne, geradeaus]
# Endungen, mit denen ein Fragewort auch passt (Plurale: Tische, Treppen, Hindernisse).
plural_endings: [e, n, en, er, s, se, sen]
names:
  obstacle: {say: Hindernis, plural: Hindernisse, asks: [Hindernis, Kiste]}
  overhang: {say: Hindernis auf Kopfhöhe, plural: Hindernisse auf Kopfhöhe, asks: [Überhang, Überhänge, Hindernis]}
  drop-off: {say: Absturzkante, plural: Absturzkanten, asks: [Kante, Absturz, Abstürze]}
  low ceiling: {say: niedrige Decke, plural: niedrige Decken, asks: [Decke, Balken, Regal, Hindernis]}
  table-height surface:
    say: Fläche in Tischhöhe
    plural: Flächen in Tischhöhe
    asks: [Tisch, Theke, Schreibtisch, Arbeitsplatte, Hindernis]
  seat: {say: Sitz, plural: Sitze, asks: [Sitz, Stuhl, Stühle, Bank, Bänke, Sofa, Hocker, sitzen, Hindernis]}
  doorway: {say: Durchgang, plural: Durchgänge, asks: [Tür, Durchgang, Durchgänge, Eingang, Eingänge, Ausgang, Ausgänge]}
  stairs up: {say: Treppe aufwärts, plural: Treppen aufwärts, asks: [Treppe, Treppenhaus, Treppenhäuser, Treppe hoch, Treppe rauf]}
  stairs down: {say: Treppe abwärts, plural: Treppen abwärts, asks: [Treppe, Treppenhaus, Treppenhäuser, Treppe runter]}
  steps down: {say: Stufen abwärts, plural: Stufen abwärts, asks: [Treppe, Stufe]}
  step up: {say: Stufe aufwärts, plural: Stufen aufwärts, asks: [Stufe, Bordstein]}
  car: {say: Auto, plural: Autos, asks: [Auto, Wagen]}
  pedestrian: {say: Person, plural: Personen, asks: [Person, Fußgänger]}
