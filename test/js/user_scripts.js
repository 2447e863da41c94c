// A layout's user scripts, compiled and run as Lichtblick's User Scripts panel does
// (packages/suite-base/src/players/UserScriptPlayer): TypeScript 5.3.3, its compiler options
// (transformerWorker/utils.ts baseCompilerOptions: strict, ES2022, CommonJS) and its ES2022
// library without the DOM (typescript/lib.ts), the script as /studio_script/index.ts next to
// ./types (userUtils/types.ts: Input, Time) and ./generatedTypes (generateTypesLib.ts: one
// type per schema of the data source, typed arrays for numeric arrays, `Time` for time
// fields), then run with `new Function("exports", "require", code)` and called with each
// input's {topic, receiveTime, message} in the order the messages came (runtimeWorker/
// registry.ts). A script that does not compile reports its diagnostics and is not run, as
// Lichtblick does not run it either.
'use strict';
const path = require('path');
const ts = require('typescript');

const PRIMITIVES = new Map([
  ['uint8', 'number'], ['int8', 'number'], ['uint16', 'number'], ['int16', 'number'],
  ['uint32', 'number'], ['int32', 'number'], ['float32', 'number'], ['float64', 'number'],
  ['int64', 'bigint'], ['uint64', 'bigint'], ['string', 'string'], ['bool', 'boolean'],
  ['time', 'Time'], ['duration', 'Duration'],
]);
const TYPED_ARRAYS = new Map([
  ['uint8', 'Uint8Array'], ['int8', 'Int8Array'], ['int16', 'Int16Array'],
  ['uint16', 'Uint16Array'], ['int32', 'Int32Array'], ['uint32', 'Uint32Array'],
  ['int64', 'BigInt64Array'], ['uint64', 'BigUint64Array'], ['float32', 'Float32Array'],
  ['float64', 'Float64Array'],
]);

const TYPES = `
import { MessageTypeByTopic, MessageTypeBySchemaName } from "./generatedTypes";
export type Message<T extends keyof MessageTypeBySchemaName> = MessageTypeBySchemaName[T];
export type Input<T extends keyof MessageTypeByTopic> = {
  topic: T;
  receiveTime: Time;
  message: MessageTypeByTopic[T];
};
export type Time = { sec: number; nsec: number };
`;

// generatedTypes.ts of a data source: topics [{name, schemaName}], datatypes Map(name ->
// [{name, type, isArray, isConstant}])
function generatedTypes(topics, datatypes) {
  const str = JSON.stringify;
  let src = 'type Time = { sec: number, nsec: number };\ntype Duration = Time;\n';
  src += 'export type MessageTypeBySchemaName = {\n';
  // a topic whose types are unknown (not subscribed) has an empty placeholder, as there
  const all = new Map(datatypes);
  for (const t of topics) if (!all.has(t.schemaName)) all.set(t.schemaName, []);
  for (const [datatype, fields] of all) {
    src += `${str(datatype)}: {\n`;
    for (const f of fields) {
      if (f.isConstant) continue;
      const typed = TYPED_ARRAYS.get(f.type);
      const primitive = PRIMITIVES.get(f.type);
      const element = primitive ?? `MessageTypeBySchemaName[${str(f.type)}]`;
      const type = f.isArray ? (typed ?? `${element}[]`) : element;
      src += `${str(f.name)}: ${type},\n`;
    }
    src += '},\n';
  }
  src += '};\nexport type MessageTypeByTopic = {\n';
  for (const t of topics) src += `${str(t.name)}: MessageTypeBySchemaName[${str(t.schemaName)}],\n`;
  return src + '};\n';
}

function compile(source, files) {
  const options = {
    strict: true, target: ts.ScriptTarget.ES2022, module: ts.ModuleKind.CommonJS,
    lib: ['lib.es2022.d.ts'], types: [],
  };
  const host = ts.createCompilerHost(options);
  const memory = new Map(Object.entries({ '/studio_script/index.ts': source, ...files }));
  const getSourceFile = host.getSourceFile.bind(host);
  const fileExists = host.fileExists.bind(host);
  const directoryExists = host.directoryExists.bind(host);
  host.fileExists = (name) => memory.has(name) || fileExists(name);
  host.directoryExists = (name) => name === '/studio_script' || directoryExists(name);
  host.readFile = (name) => memory.get(name) ?? ts.sys.readFile(name);
  host.getSourceFile = (name, target) => memory.has(name)
    ? ts.createSourceFile(name, memory.get(name), target, true) : getSourceFile(name, target);
  let code;
  host.writeFile = (name, data) => { if (name === '/studio_script/index.js') code = data; };
  const program = ts.createProgram(['/studio_script/index.ts'], options, host);
  program.emit();
  const diagnostics = [...program.getSemanticDiagnostics(), ...program.getSyntacticDiagnostics()]
    .filter((d) => d.category === ts.DiagnosticCategory.Error)
    .map((d) => `${d.file ? path.basename(d.file.fileName) : ''}: ${
      ts.flattenDiagnosticMessageText(d.messageText, '\n')}`);
  return { code, diagnostics };
}

// The layout's scripts for a data source; each {name, inputs, output, diagnostics, process}
// with process(event) -> the output message or undefined.
function userScripts(layout, topics, datatypes) {
  const files = {
    '/studio_script/types.ts': TYPES,
    '/studio_script/generatedTypes.ts': generatedTypes(topics, datatypes),
  };
  return Object.values(layout.userNodes ?? {}).map(({ name, sourceCode }) => {
    const inputs = JSON.parse(/export const inputs = (\[[^\]]*\])/.exec(sourceCode)[1]);
    const output = /export const output = "([^"]+)"/.exec(sourceCode)[1];
    const { code, diagnostics } = compile(sourceCode, files);
    let process;
    if (diagnostics.length === 0) {
      const exports = {};
      const require = (id) => { throw new Error(`User script required unknown module: '${id}'`); };
      // eslint-disable-next-line no-new-func
      new Function('exports', 'require', code)(exports, require);
      process = exports.default;
    }
    return { name, inputs, output, diagnostics, process };
  });
}

module.exports = { userScripts, generatedTypes };
